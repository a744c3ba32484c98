"""Benchmark (#24): example 1, IAFC, sampled, the output y only (noise std 1e-4, quantum 1e-4, one sample late).

Run:  python benchmarks/output_feedback.py [--repeats 10]

For each observer (``high-gain``, ``luenberger``, ``levant`` at their defaults, :meth:`hysfuzz.Scenario.
output_feedback`) against the full-state run of the same scenario, measured in this process:

- the MSE (34) after 1 s over 0-20 s (goal: within 3x of the full state's);
- the reversals of u over 0-20 s (noise reaching the actuator; goal: within 3x);
- a 200 s run: finished without failure and without divergence (goal);
- the cost of the sampled loop: median wall time of ``simulate`` over ``--repeats`` runs of 20 s (both
  compiled and warmed up beforehand), with the observer over full state (goal: <= 1.5x).

Prints one line per observer and a JSON object at the end; the numbers are this machine's, not a test.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import cpu_model  # noqa: E402

import hysfuzz as hf  # noqa: E402
from hysfuzz.reproduction.metrics import reversals  # noqa: E402

SENSOR = {"noise": 1e-4, "quantum": 1e-4, "delay": 1}
OBSERVERS = ("high-gain", "luenberger", "levant")


def _median_wall(sc: hf.Scenario, repeats: int) -> float:
    hf.simulate(sc, mode="sampled")  # compiled and cached
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        hf.simulate(sc, mode="sampled")
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def measure(repeats: int = 10) -> dict:
    sc = hf.examples.example1()
    full = hf.simulate(sc, mode="sampled")
    out = {"full": {"mse_after_1s": full.mse(after=1.0), "reversals": reversals(full.u),
                    "wall_s": _median_wall(sc, repeats)}}
    for ob in OBSERVERS:
        fb = sc.output_feedback(observer=ob, **SENSOR)
        r = hf.simulate(fb, mode="sampled", raise_on_failure=False)
        long = hf.simulate(fb, mode="sampled", T=200.0, raise_on_failure=False)
        row = {"status": r.status, "mse_after_1s": r.mse(after=1.0) if r.t[-1] >= 1.0 else None,
               "reversals": reversals(r.u), "estimation_rms": r.estimation_rms,
               "status_200s": long.status, "t_end_200s": float(long.t[-1]),
               "max_abs_e_200s": float(np.max(np.abs(long.e))), "message": r.message or long.message}
        row["wall_s"] = _median_wall(fb, repeats) if r.status == "ok" else None
        f = out["full"]
        row["mse_ratio"] = None if row["mse_after_1s"] is None else row["mse_after_1s"] / f["mse_after_1s"]
        row["reversals_ratio"] = row["reversals"] / max(f["reversals"], 1)
        row["cost_ratio"] = None if row["wall_s"] is None else row["wall_s"] / f["wall_s"]
        out[ob] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    res = measure(args.repeats)
    f = res["full"]
    print(f"{cpu_model()}; example 1, IAFC, sampled 1 kHz, y with noise 1e-4, quantum 1e-4, delay 1 sample")
    print(f"full state: MSE(1-20 s) {f['mse_after_1s']:.4g}, reversals {f['reversals']}, "
          f"loop {f['wall_s'] * 1e3:.1f} ms / 20 s")
    for ob in OBSERVERS:
        r = res[ob]
        mse = "-" if r["mse_after_1s"] is None else f"{r['mse_after_1s']:.4g} ({r['mse_ratio']:.3g}x)"
        cost = "-" if r["cost_ratio"] is None else f"{r['cost_ratio']:.3g}x"
        print(f"{ob}: {r['status']}; MSE(1-20 s) {mse} [goal 3x]; reversals {r['reversals']} "
              f"({r['reversals_ratio']:.3g}x) [goal 3x]; 200 s: {r['status_200s']} to t = {r['t_end_200s']:g} s; "
              f"loop cost {cost} [goal 1.5x]; RMS estimation error {r['estimation_rms']}")
    print(json.dumps(res, default=float))


if __name__ == "__main__":
    main()
