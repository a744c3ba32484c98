"""Benchmark: 1000 runs of example 1 (sampled mode, 20 s at 1 kHz) with hysfuzz.sweep; target < 20 s on 2 cores.

Run:  python benchmarks/sweep_example1.py [--runs 1000]

The runs draw the plant parameter a uniformly in [0.5, 1.5] and the seed of theta(0) (``example1(seed, a)``).
The default local path (one process per core) and threads in one process (``processes=False``; the compiled
loop releases the GIL) are timed on the same sweep, with wall and CPU time, and their MSEs compared.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from closed_loop_example1 import machine  # noqa: E402

from hysfuzz.sweeps import integers, sweep, uniform  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    params = {"plant.a": uniform(0.5, 1.5), "seed": integers(0, 10_000)}
    t0 = time.perf_counter()
    sweep("example1", params, runs=2, progress=False)  # builds (or loads) the compiled loop once
    print(f"warm-up (classify parameters, build or load the compiled loop): {time.perf_counter() - t0:.2f} s")
    import resource

    def cpu() -> float:
        me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime

    ncpu = os.cpu_count() or 1
    tables = {}
    for label, kw in (("processes (default)", {}), ("threads (processes=False)", {"processes": False})):
        c0, t0 = cpu(), time.perf_counter()
        res = sweep("example1", params, runs=args.runs, progress=True, **kw)
        wall, used = time.perf_counter() - t0, cpu() - c0
        tab = tables[label] = res.table
        print(f"{label}, {ncpu} cores: {args.runs} runs in {wall:.2f} s wall ({wall / args.runs * 1e3:.2f} ms a run;"
              f" CPU {used:.2f} s = {used / args.runs * 1e3:.2f} ms a run), {int((tab.status == 'ok').sum())} ok; "
              f"per 1000 runs {wall / args.runs * 1000:.1f} s wall (target < 20 s: "
              f"{'met' if wall / args.runs * 1000 < 20 else 'NOT met'}); CPU-bound estimate on {ncpu} idle cores "
              f"{used / args.runs * 1000 / ncpu:.1f} s")
    a, b = tables.values()
    print(f"  MSE: median {a.mse.median():.4e}, min {a.mse.min():.4e}, max {a.mse.max():.4e}; "
          f"processes and threads give equal MSEs: {np.allclose(a.mse, b.mse, rtol=1e-13, atol=0)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
