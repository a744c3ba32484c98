"""Benchmark (#24): example 1, IAFC, sampled, the output y only (noise std 1e-4, quantum 1e-4, one sample late).

Run:  python benchmarks/output_feedback.py [--repeats 10]

For each observer (``high-gain``, ``luenberger``, ``levant`` at their defaults, :meth:`hysfuzz.Scenario.
output_feedback`) against the full-state run of the same scenario, measured in this process:

- the MSE (34) after 1 s over 0-20 s (goal: within 3x of the full state's);
- the reversals of u over 0-20 s (noise reaching the actuator; goal: within 3x);
- a 200 s run: finished without failure and without divergence (goal);
- the cost of the sampled loop: median wall time of ``simulate`` over ``--repeats`` runs of 20 s (both
  compiled and warmed up beforehand, the full-state and the observer runs interleaved so that a change of the
  machine's load falls on both), with the observer over full state (goal: <= 1.5x).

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


def _walls(scs: list[hf.Scenario], repeats: int) -> list[float]:
    """Median wall times (s) of a 20 s sampled ``simulate`` of each scenario, the runs interleaved."""
    for sc in scs:
        hf.simulate(sc, mode="sampled")  # compiled and cached
    ts: list[list[float]] = [[] for _ in scs]
    for _ in range(repeats):
        for i, sc in enumerate(scs):
            t0 = time.perf_counter()
            hf.simulate(sc, mode="sampled")
            ts[i].append(time.perf_counter() - t0)
    return [float(np.median(t)) for t in ts]


def measure(repeats: int = 10) -> dict:
    sc = hf.examples.example1()
    full = hf.simulate(sc, mode="sampled")
    out = {"full": {"mse_after_1s": full.mse(after=1.0), "reversals": reversals(full.u)}}
    for ob in OBSERVERS:
        fb = sc.output_feedback(observer=ob, **SENSOR)
        r = hf.simulate(fb, mode="sampled", raise_on_failure=False)
        long = hf.simulate(fb, mode="sampled", T=200.0, raise_on_failure=False)
        ok = r.status == "ok"
        row = {"status": r.status, "t_end": float(r.t[-1]), "mse_after_1s": r.mse(after=1.0) if ok else None,
               "reversals": reversals(r.u) if ok else None, "estimation_rms": r.estimation_rms if ok else None,
               "status_200s": long.status, "t_end_200s": float(long.t[-1]), "message": r.message or long.message}
        f = out["full"]
        if ok:
            w_full, w_fb = _walls([sc, fb], repeats)
            row.update(wall_s=w_fb, wall_full_s=w_full, cost_ratio=w_fb / w_full,
                       mse_ratio=row["mse_after_1s"] / f["mse_after_1s"],
                       reversals_ratio=row["reversals"] / max(f["reversals"], 1))
        out[ob] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    res = measure(args.repeats)
    f = res["full"]
    print(f"{cpu_model()}; example 1, IAFC, sampled 1 kHz, y with noise 1e-4, quantum 1e-4, delay 1 sample")
    print(f"full state: MSE(1-20 s) {f['mse_after_1s']:.4g}, reversals {f['reversals']}")
    for ob in OBSERVERS:
        r = res[ob]
        if r["status"] != "ok":
            print(f"{ob}: fails at t = {r['t_end']:g} s (0-20 s run); 200 s: {r['status_200s']} at "
                  f"t = {r['t_end_200s']:g} s")
            continue
        print(f"{ob}: MSE(1-20 s) {r['mse_after_1s']:.4g} ({r['mse_ratio']:.3g}x) [goal 3x]; reversals "
              f"{r['reversals']} ({r['reversals_ratio']:.3g}x) [goal 3x]; 200 s: {r['status_200s']} to "
              f"t = {r['t_end_200s']:g} s; loop {r['wall_s'] * 1e3:.1f} ms against {r['wall_full_s'] * 1e3:.1f} ms "
              f"full state per 20 s: {r['cost_ratio']:.3g}x [goal 1.5x]; RMS estimation error "
              f"{', '.join(f'{v:.3g}' for v in r['estimation_rms'])}")
    print(json.dumps(res, default=float))


if __name__ == "__main__":
    main()
