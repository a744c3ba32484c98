"""Settling time, residual error and reversals of the input of a closed-loop run (the results page's discussion)."""

from __future__ import annotations

import numpy as np

from ..simulation import SimulationResult

__all__ = ["settling_time", "residual_error", "reversals", "REVERSAL_REL_TOL"]

#: increments of u at or below this fraction of max |u| count as "not moving" in :func:`reversals`
REVERSAL_REL_TOL = 1e-9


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


def reversals(u: np.ndarray, *, rel_tol: float = REVERSAL_REL_TOL, abs_tol: float = 1e-12) -> int:
    """Number of reversals of the input u: sign changes of its increments beyond numerical noise.

    The increments :math:`\\Delta u_k = u_{k+1} - u_k` on the output grid with
    :math:`|\\Delta u_k| \\le \\max(\\text{abs\\_tol},\\ \\text{rel\\_tol}\\,\\max|u|)` are dropped (u not
    moving: a held or saturated input, or rounding of a constant); a reversal is a sign change between two
    consecutive remaining increments. The threshold is far below any motion the hysteresis responds to
    (1e-9 of the input's range) and far above rounding of u (1e-16 relative), so the count does not depend on
    it within those decades. Use the same grid for both modes (the default 1 ms output grid).

    Parameters
    ----------
    u : array_like
        The input on a grid (e.g. ``SimulationResult.u``), units of u.
    rel_tol : float
        The noise threshold relative to max |u|.
    abs_tol : float
        The absolute noise threshold, in units of u.

    Returns
    -------
    int
    """
    u = np.asarray(u, dtype=float)
    if u.size < 3:
        return 0
    du = np.diff(u)
    thr = max(float(abs_tol), float(rel_tol) * float(np.max(np.abs(u))))
    sg = np.sign(du[np.abs(du) > thr])
    return int(np.count_nonzero(sg[1:] != sg[:-1]))


def reversals_per_20s(result: SimulationResult) -> float:
    """:func:`reversals` of ``result.u`` scaled to a 20-s run (the paper's horizon)."""
    span = float(result.t[-1] - result.t[0]) if result.t.size > 1 else 0.0
    return float("nan") if span <= 0 else reversals(result.u) * 20.0 / span
