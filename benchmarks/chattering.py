"""Chattering runs in continuous mode: examples 2 and 3 with the ABC at the paper's bound u_s = 10, 20 s (#27).

Run:  python benchmarks/chattering.py

The ABC's command rides the bound (u bang-bang between -10 and +10 through the actuator lag, a ~500 Hz cycle):
CVODES resolves that cycle at rtol = 1e-8 with ~200 steps per 1-ms output step. The default
(``integrator="auto"``) integrates the chunks after the first such chunk by fixed-step RK4
(:mod:`hysfuzz.simulation.continuous`); ``integrator="cvodes"`` is the formulation before, run in the same process
as the baseline. Each pair is built (and compiled, or loaded from the disk cache) by a 2-s run before it is
timed. Printed: wall and process CPU time (the machine is shared: the CPU time is the comparable number; the
load average is printed), the MSE (34), the reversals of u, its total variation and mean square on the 1-ms
grid (effort measures of the chattering, which depend on the trajectory: see docs/guide/simulation.md), and from
when RK4 ran; the last line says whether
the MSEs agree to 3 significant digits and the ratio of the CPU times.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from _machine import cpu_model  # noqa: E402

import hysfuzz as hf  # noqa: E402
from hysfuzz.reproduction.metrics import reversals  # noqa: E402

EXAMPLES = ("example2", "example3")
INTEGRATORS = ("cvodes", "auto")  # before, after


def timed(example: str, integrator: str) -> dict:
    sc = hf.examples.get(example)
    hf.simulate(sc, "abc", T=2.0, integrator=integrator)  # build and compile outside the timing
    w0, c0 = time.perf_counter(), time.process_time()
    r = hf.simulate(sc, "abc", integrator=integrator)
    return {"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0, "mse": r.mse(),
            "reversals": reversals(r.u), "tv_u": float(np.sum(np.abs(np.diff(r.u)))),
            "mean_u2": float(np.mean(r.u ** 2)),
            "fixed_step_from": r.settings["fixed_step_from"]}


def main() -> None:
    print(f"machine: {cpu_model()}, nproc = {os.cpu_count()}, Python {platform.python_version()}, "
          f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print("| example | integrator | wall (s) | CPU (s) | MSE (34) | reversals of u | TV(u) | mean u^2 | RK4 from (s) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    rows = {}
    for ex in EXAMPLES:
        for integ in INTEGRATORS:
            r = rows[ex, integ] = timed(ex, integ)
            fs = "-" if r["fixed_step_from"] is None else f"{r['fixed_step_from']:g}"
            print(f"| {ex} ABC | {integ} | {r['wall']:.3f} | {r['cpu']:.3f} | {r['mse']:.6e} | {r['reversals']} "
                  f"| {r['tv_u']:.4g} | {r['mean_u2']:.4g} | {fs} |", flush=True)
    for ex in EXAMPLES:
        b, a = rows[ex, "cvodes"], rows[ex, "auto"]
        same = f"{a['mse']:.3g}" == f"{b['mse']:.3g}"
        print(f"{ex}: MSE to 3 digits {'the same' if same else 'DIFFERENT'} ({a['mse']:.6e} vs {b['mse']:.6e}, "
              f"relative {abs(a['mse'] / b['mse'] - 1):.1e}); CPU {b['cpu']:.2f} s -> {a['cpu']:.2f} s "
              f"({b['cpu'] / a['cpu']:.1f}x), wall {b['wall']:.2f} s -> {a['wall']:.2f} s")


if __name__ == "__main__":
    main()
