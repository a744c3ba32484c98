"""Helpers of the sweep store tests: a picklable, optionally slow builder and the script the signal tests run."""

from __future__ import annotations

import os
import sys
import time

import hysfuzz as h


def slow_build(p: dict) -> h.Scenario:
    """example1(seed=p["seed"]), sleeping $SWEEP_TEST_DELAY seconds first (to catch a sweep mid-way)."""
    time.sleep(float(os.environ.get("SWEEP_TEST_DELAY", "0")))
    return h.examples.example1(seed=p["seed"])


PARAMS = {"seed": list(range(16))}
KW = dict(mode="sampled", T=0.5, chunk_size=1, progress=False)


def main(argv: list[str]) -> int:
    """``python sweep_helpers.py STORE OUT [pool]``: the sweep the store tests interrupt."""
    store, out = argv[0], argv[1]
    kw = dict(KW)
    if len(argv) > 2 and argv[2] == "pool":
        import multiprocessing

        from hysfuzz.sweeps.workers import process_pool

        ex = process_pool(2)
        ex.submit(os.getpid).result()
        for _ in range(4):
            ex.submit(time.sleep, 0.01).result()
        print("workers", *[c.pid for c in multiprocessing.active_children()], flush=True)
        kw["executor"] = ex
    else:
        kw["workers"] = 1
    print("main", os.getpid(), flush=True)
    try:
        res = h.sweep(slow_build, PARAMS, store=store, out=out, **kw)
    except h.errors.HysfuzzError as exc:
        print("error", exc, flush=True)
        return 3
    print("rows", len(res.table), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
