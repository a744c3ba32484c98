"""Benchmark: how long hysfuzz.tune takes from a slider move to the redrawn panel, example 1, sampled mode (#29).

Run:  python benchmarks/tune_latency.py [--moves 30] [--baseline 3]

A move is ``Tuner.set(...)``, the path a slider takes: the design built (Controller.replace, Scenario.replace),
checked (design_report), run (the compiled template of hysfuzz.tuning.engine.FastLoop), its metrics computed and
the figure redrawn into the panel's PNG (with the panel built, when ipywidgets is installed). Every move is a new
value (no cache serves it). The baseline, in the same process, is what a move costs without the tuner's two
devices: simulate() of the new design (a loop compiled for each new value) and a full draw of the figure. The
target is a median below 150 ms on this machine. A move runs on one thread, so on an idle core its wall time is
its CPU time; on a shared machine (load average above the core count) the wall time measures the other processes
too, and the target is judged on the CPU time (both are printed, with the load average).
"""

from __future__ import annotations

import argparse
import io
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _machine import cpu_model  # noqa: E402

import hysfuzz as hf  # noqa: E402

TARGET_S = 0.150


def _timed(fn) -> tuple[float, float]:
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def _summary(name: str, walls: list[float], cpus: list[float]) -> tuple[float, float]:
    med, cpu = statistics.median(walls), statistics.median(cpus)
    print(f"{name:44s} wall median {1000 * med:6.1f} ms, max {1000 * max(walls):6.1f} ms;"
          f"  CPU median {1000 * cpu:6.1f} ms   ({len(walls)} moves)")
    return med, cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=30, help="moves of each kind timed")
    ap.add_argument("--baseline", type=int, default=3, help="baseline moves (each compiles a loop, about 1 s)")
    args = ap.parse_args(argv)
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, {platform.python_version()}, load average "
          f"{', '.join(f'{v:.1f}' for v in os.getloadavg())}")
    t0 = time.perf_counter()
    tuner = hf.tune("example1")
    panel = hf.tuning.widget_support() is None
    if panel:
        tuner.widget  # noqa: B018 - build the panel: every move then renders into it
    print(f"tuner built in {time.perf_counter() - t0:.2f} s (panel: {panel}, compiled template: {tuner.fast})")
    n = args.moves
    kinds = {
        "gamma1 (a loop input)": [{"gamma1": 30.0 + 1.7 * i} for i in range(n)],
        "k and q (P of (28) solved again)": [{"k": [8.0 + 0.1 * i, 1.0 + 0.05 * i], "Q": 40.0 + i} for i in range(n)],
        "T (the axes' limits change: a full draw)": [{"T": 10.0 + 0.5 * (i % 2) + i} for i in range(n)],
    }
    medians = {}
    for name, moves in kinds.items():
        tuner.set(gamma1=35.0, k=[10.0, 1.0], Q=50.0, T=20.0)
        times = [_timed(lambda m=m: tuner.set(**m)) for m in moves]
        assert tuner.error is None, tuner.error
        medians[name] = _summary(name, [w for w, _ in times], [c for _, c in times])
    tuner.set(gamma1=35.0, k=[10.0, 1.0], Q=50.0, T=20.0)
    # the baseline: simulate() of each new design and a full draw (no template, no blitting)
    sc = hf.examples.example1()
    fig = tuner.figure

    def baseline(g: float) -> None:
        s2 = sc.replace(controllers={**sc.controllers, "iafc": sc.controller("iafc").replace(gamma1=g)})
        hf.simulate(s2, "iafc", mode="sampled")
        fig.savefig(io.BytesIO(), format="png")

    base = [_timed(lambda g=g: baseline(g)) for g in (33.3 + 0.37 * i for i in range(args.baseline))]
    b = _summary("baseline: simulate() + full draw", [w for w, _ in base], [c for _, c in base])
    g = medians["gamma1 (a loop input)"]
    print(f"ratio baseline / tuner (gamma1 moves): wall {b[0] / g[0]:.1f}, CPU {b[1] / g[1]:.1f}")
    shared = os.getloadavg()[0] > (os.cpu_count() or 1)
    which = 1 if shared else 0
    ok = all(medians[k][which] < TARGET_S for k in ("gamma1 (a loop input)", "k and q (P of (28) solved again)"))
    print(f"target: median below {1000 * TARGET_S:.0f} ms for gamma1 and k, q moves, judged on the "
          f"{'CPU time (the machine is shared)' if shared else 'wall time'}: {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
