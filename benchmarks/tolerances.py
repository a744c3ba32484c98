"""Convergence of the continuous mode in its tolerances: example 1, IAFC, 20 s, against a tight reference run.

Run:  python benchmarks/tolerances.py

For each (rtol, atol) pair (atol = rtol / 100, the ratio of the defaults) the MSE (34), its relative distance to
the reference MSE and max |y - y_ref| over the 1 ms grid, with the reference at rtol = 1e-12, atol = 1e-14.
The defaults of :func:`hysfuzz.simulate` are the loosest pair in the table whose MSE is within 1e-7 relative of
the reference's (below a unit of the 7th significant digit the benchmarks print, about 1.8e-7 relative here) and
whose output is within 1e-7 of the reference everywhere (``RULE``). The MSE is compared by its relative difference,
not by its printed digits: two numbers 1e-12 apart can print different 7th digits at a rounding boundary;
:func:`table` goes onto docs/performance.md
(``benchmarks/performance_page.py``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import hysfuzz as hf  # noqa: E402

RTOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
REF = (1e-12, 1e-14)
RULE = ("MSE within 1e-7 relative of the reference's (below a unit of its 7th significant digit) and "
        "max |y - y_ref| <= 1e-7")
MSE_REL, DY = 1e-7, 1e-7


def _run(rtol: float, atol: float):
    sc = hf.examples.example1()
    hf.simulate(sc, rtol=rtol, atol=atol)  # build (and compile) outside the timing
    t0 = time.perf_counter()
    r = hf.simulate(sc, rtol=rtol, atol=atol)
    return r, time.perf_counter() - t0


def table() -> tuple[list[dict], dict, tuple[float, float]]:
    """(rows, reference row, the pair RULE picks); rows have rtol, atol, mse, mse_rel, max_dy, wall."""
    ref, wref = _run(*REF)
    rows = []
    for rtol in RTOLS:
        r, w = _run(rtol, rtol / 100)
        rows.append({"rtol": rtol, "atol": rtol / 100, "mse": r.mse(), "mse_rel": abs(r.mse() / ref.mse() - 1),
                     "max_dy": float(np.max(np.abs(r.x[:, 0] - ref.x[:, 0]))), "wall": w})
    ok = [row for row in rows if row["mse_rel"] <= MSE_REL and row["max_dy"] <= DY]
    pick = (ok[0]["rtol"], ok[0]["atol"]) if ok else (float("nan"), float("nan"))
    return rows, {"rtol": REF[0], "atol": REF[1], "mse": ref.mse(), "wall": wref}, pick


def markdown(rows: list[dict], ref: dict) -> str:
    out = ["| rtol | atol | MSE (34) | relative MSE difference | max abs(y - y_ref) | wall (s) |",
           "|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        out.append(f"| {r['rtol']:.0e} | {r['atol']:.0e} | {r['mse']:.6e} | {r['mse_rel']:.1e} | "
                   f"{r['max_dy']:.1e} | {r['wall']:.3f} |")
    out.append(f"| {ref['rtol']:.0e} (reference) | {ref['atol']:.0e} | {ref['mse']:.6e} | | | {ref['wall']:.3f} |")
    return "\n".join(out)


if __name__ == "__main__":
    rows, ref, pick = table()
    print(markdown(rows, ref))
    print(f"rule: {RULE}: loosest pair rtol = {pick[0]:g}, atol = {pick[1]:g}")
