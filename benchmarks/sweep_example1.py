"""Benchmark: 1000 runs of example 1 (sampled mode, 20 s at 1 kHz) with hysfuzz.sweep; target < 20 s on 2 cores.

Run:  python benchmarks/sweep_example1.py [--runs 1000] [--processes]

The runs draw the plant parameter a uniformly in [0.5, 1.5] and the seed of theta(0) (``example1(seed, a)``).
Local threads (the default: one compiled loop, GIL released) and, with --processes, a ProcessPoolExecutor with
one process per core are timed on the same sweep, and their MSEs compared.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from closed_loop_example1 import machine  # noqa: E402

from hysfuzz.sweep import integers, sweep, uniform  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--processes", action="store_true", help="also time a ProcessPoolExecutor")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    params = {"plant.a": uniform(0.5, 1.5), "seed": integers(0, 10_000)}
    t0 = time.perf_counter()
    sweep("example1", params, runs=2, progress=False)  # builds (or loads) the compiled loop once
    print(f"warm-up (classify parameters, build or load the compiled loop): {time.perf_counter() - t0:.2f} s")
    c0 = time.process_time()
    t0 = time.perf_counter()
    res = sweep("example1", params, runs=args.runs, progress=True)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    tab = res.table
    print(f"threads ({os.cpu_count()}): {args.runs} runs in {wall:.2f} s wall ({wall / args.runs * 1e3:.2f} ms a run; "
          f"process CPU {cpu:.2f} s), {int((tab.status == 'ok').sum())} ok; "
          f"per 1000 runs {wall / args.runs * 1000:.1f} s wall, {cpu / args.runs * 1000 / (os.cpu_count() or 1):.1f} s "
          f"CPU / core (target < 20 s: {'met' if wall / args.runs * 1000 < 20 else 'NOT met'})")
    print(f"  MSE: median {tab.mse.median():.4e}, min {tab.mse.min():.4e}, max {tab.mse.max():.4e}")
    if args.processes:
        with ProcessPoolExecutor(os.cpu_count()) as ex:
            sweep("example1", params, runs=2 * (os.cpu_count() or 1), progress=False, executor=ex, chunk_size=1)
            t0 = time.perf_counter()
            rp = sweep("example1", params, runs=args.runs, progress=False, executor=ex)
            wp = time.perf_counter() - t0
        same = np.allclose(rp.table.mse, tab.mse, rtol=1e-13, atol=0)
        print(f"processes ({os.cpu_count()}): {wp:.2f} s wall; MSEs equal to the threaded run: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
