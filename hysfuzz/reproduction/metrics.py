"""Settling time, residual error and reversals of the input of a closed-loop run (the results page's discussion).

:func:`reversals` and :data:`REVERSAL_REL_TOL` live in :mod:`hysfuzz.simulation.effort` (with the other effort
measures of :meth:`~hysfuzz.SimulationResult.metrics`) and are re-exported here.
"""

from __future__ import annotations

import numpy as np

from ..simulation import SimulationResult
from ..simulation.effort import REVERSAL_REL_TOL, reversals

__all__ = ["settling_time", "residual_error", "reversals", "REVERSAL_REL_TOL"]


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


def reversals_per_20s(result: SimulationResult) -> float:
    """:func:`reversals` of ``result.u`` scaled to a 20-s run (the paper's horizon)."""
    span = float(result.t[-1] - result.t[0]) if result.t.size > 1 else 0.0
    return float("nan") if span <= 0 else reversals(result.u) * 20.0 / span
