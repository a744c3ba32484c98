"""The IAFC runs behind the results page's discussion: how much the unpublished choices move the MSE."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .. import examples as _examples
from ..scenario import Scenario
from ..simulation import MODES
from .records import ReproductionReport
from .runs import run_example

__all__ = ["sensitivity_runs"]


def sensitivity_runs(report: ReproductionReport, seeds: Sequence[int] = (1, 2, 3)) -> list[dict[str, Any]]:
    """IAFC runs that show how much the unpublished choices move the MSE (for the discussion).

    With the report's horizon and mode: example 1 with other ``seeds`` for theta_f(0), theta_g(0); example 2
    with theta_f0 = "uniform" instead of zeros (Table 2 is missing); and every example of the report in the
    other simulation mode (the du/dt handling). Returns rows ``{"what", "example", "mode", "mse",
    "mse_after_1s"}``; the baseline rows of the report are included for comparison.
    """
    rows: list[dict[str, Any]] = []
    T = report.T if math.isfinite(report.T) else None
    base = {(r.example, r.controller): r for r in report.records}

    def add(what: str, sc: Scenario | str, mode: str) -> None:
        rec = run_example(sc, "iafc", mode=mode, T=T).record
        rows.append({"what": what, "example": rec.example, "mode": mode, "mse": rec.mse,
                     "mse_after_1s": rec.mse_after_1s})

    if ("example1", "iafc") in base:
        r = base[("example1", "iafc")]
        rows.append({"what": "seed 0 (the table)", "example": "example1", "mode": report.mode, "mse": r.mse,
                     "mse_after_1s": r.mse_after_1s})
        for sd in seeds:
            add(f"seed {sd}", _examples.example1(seed=sd), report.mode)
    if ("example2", "iafc") in base:
        r = base[("example2", "iafc")]
        rows.append({"what": "theta_f(0) = 0 (the table)", "example": "example2", "mode": report.mode,
                     "mse": r.mse, "mse_after_1s": r.mse_after_1s})
        add("theta_f(0) uniform in [0, 1], seed 0", _examples.example2(theta_f0="uniform"), report.mode)
    other = MODES[1 - MODES.index(report.mode)]
    for ex, c in base:
        if c == "iafc" and ex in _examples.EXAMPLES:
            add(f"{other} mode (table: {report.mode})", ex, other)
    return rows
