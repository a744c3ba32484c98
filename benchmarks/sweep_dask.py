"""Benchmark: throughput of a sweep on a dask.distributed LocalCluster of 1 and 2 workers, into the SQLite store.

Run:  python benchmarks/sweep_dask.py [--runs 400] [--T 20]

The sweep is example 1, sampled mode, ``--T`` s at 1 kHz, ``plant.a`` uniform in [0.5, 1.5] and the seed of theta(0)
drawn from [0, 10000). Each cluster has one single-threaded worker process per "worker"; the client (this process)
claims runs in the store, submits chunks and writes the results as they come. Cluster start-up and the first
compilation (a warm-up sweep on the same cluster) are not timed. A local sweep (this process, all cores) of the same
runs is timed for comparison, and the MSEs of all three are compared. Prints a Markdown table (docs/sweep.md).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import cpu_model  # noqa: E402

from hysfuzz.sweeps import integers, sweep, uniform  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--T", type=float, default=20.0)
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    params = {"plant.a": uniform(0.5, 1.5), "seed": integers(0, 10_000)}
    kw = dict(runs=args.runs, T=args.T, mode="sampled", progress=False)
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores; example 1, sampled, T = {args.T:g} s, {args.runs} runs")
    rows, tables = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        sweep("example1", params, **{**kw, "runs": 2})  # compile (or load) the loop once
        t0 = time.perf_counter()
        tables["local"] = sweep("example1", params, store=Path(tmp) / "local.sqlite", **kw).table
        wall = time.perf_counter() - t0
        rows.append(("local, this process (all cores)", wall))
        for n in (1, 2):
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                              silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
                ex = client.get_executor()
                sweep("example1", params, executor=ex, **{**kw, "runs": 2 * n})  # warm-up on every worker
                t0 = time.perf_counter()
                tables[n] = sweep("example1", params, executor=ex, store=Path(tmp) / f"dask{n}.sqlite", **kw).table
                wall = time.perf_counter() - t0
            rows.append((f"Dask LocalCluster, {n} worker{'s' if n > 1 else ''}", wall))
    print()
    print("| run on | wall (s) | runs/s | ms a run |")
    print("|---|---:|---:|---:|")
    for label, wall in rows:
        print(f"| {label} | {wall:.2f} | {args.runs / wall:.0f} | {wall / args.runs * 1e3:.2f} |")
    same = all(np.array_equal(tables["local"]["mse"], tables[n]["mse"]) for n in (1, 2))
    print(f"\nMSEs equal to the local sweep's (bit for bit): {same}; all ok: "
          f"{all((t['status'] == 'ok').all() for t in tables.values())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
