"""Settling time and residual error of a closed-loop run (the results page's discussion)."""

from __future__ import annotations

import numpy as np

from ..simulation import SimulationResult

__all__ = ["settling_time", "residual_error"]


def settling_time(result: SimulationResult, tol: float = 0.02) -> float | None:
    """First time after which |e1| stays below ``tol`` times the reference's peak |y_m| (None: never)."""
    if result.t.size == 0:
        return None
    bound = tol * float(np.max(np.abs(result.y_ref)))
    outside = np.nonzero(np.abs(result.e) > bound)[0]
    if outside.size == 0:
        return float(result.t[0])
    k = int(outside[-1])
    return None if k == result.t.size - 1 else float(result.t[k + 1])


def residual_error(result: SimulationResult, last: float = 0.25) -> float:
    """Largest |e1| over the last fraction ``last`` of the run (units of y)."""
    if result.t.size == 0:
        return float("nan")
    mask = result.t >= result.t[0] + (1.0 - last) * (result.t[-1] - result.t[0]) - 1e-12
    return float(np.max(np.abs(result.e[mask])))
