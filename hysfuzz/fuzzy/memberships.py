"""Gaussian memberships, paper (32) (and (33) with its minus sign restored), and the clip ranges of a grid input.

:func:`gaussian` works on numpy arrays and on CasADi ``SX``/``MX`` expressions. The clip ranges are the points
beyond which the normalised memberships of one input are one-hot in double precision (see
:class:`~hysfuzz.fuzzy.FuzzyBasis`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._validate import positive
from ..errors import ParameterError

__all__ = ["gaussian"]

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def _is_casadi(*values: Any) -> bool:
    return any(isinstance(v, _CASADI_TYPES) for v in values)


def gaussian(x: Any, centre: Any, width: Any = 1.0) -> Any:
    """Gaussian membership function, paper (32) (and (33) with its minus sign restored).

    ``mu(x) = exp(-(x - centre)^2 / (2 width^2))``

    Parameters
    ----------
    x : float, array_like, casadi.SX or casadi.MX
        Input value(s), in the units of the input variable.
    centre : float, array_like or casadi expression
        Centre of the membership (same units as ``x``); broadcast against ``x``.
    width : float, array_like or casadi expression, optional
        Standard deviation of the Gaussian (same units as ``x``), > 0. Default 1, as in the paper.

    Returns
    -------
    numpy.ndarray or casadi expression
        Membership grade(s) in (0, 1]; a CasADi expression if any argument is a CasADi type.

    Raises
    ------
    ParameterError
        If a numeric ``width`` is not finite and > 0.
    """
    if _is_casadi(x, centre, width):
        if not _is_casadi(width):
            w = np.asarray(width, dtype=float)
            if w.size != 1:
                raise ParameterError(
                    f"width must be a scalar for CasADi inputs (got shape {w.shape})"
                )
            positive("width", float(w.ravel()[0]))
        return ca.exp(-((x - centre) ** 2) / (2 * width**2))
    w = np.asarray(width, dtype=float)
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ParameterError(f"width must be finite and > 0 (got width={w.tolist()})")
    d = np.asarray(x, dtype=float) - np.asarray(centre, dtype=float)
    return np.exp(-(d**2) / (2 * w**2))


def _clip_range_sets(c: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """``(lo, hi)`` for memberships of different widths ``w`` (one per centre): beyond them the normalised
    memberships are one-hot in double precision (the widest set's exponent leads by more than 800, growing)."""
    span = float(c[-1] - c[0]) if c.size > 1 else 1.0
    L = max(span, float(np.max(w)))
    big = np.finfo(float).max
    for _ in range(2000):
        ok = True
        for x in (c[0] - L, c[-1] + L, c[0] - 2 * L, c[-1] + 2 * L):
            a = -((x - c) ** 2) / (2.0 * w**2)
            if np.sum(a - a.max() > -800.0) != 1:
                ok = False
                break
        if ok:
            return float(c[0] - L), float(c[-1] + L)
        L *= 2.0
        if not np.isfinite(L) or L > big / 4:
            break
    return -big, big


def _clip_range(c: np.ndarray, width: float) -> tuple[float, float]:
    """``(lo, hi)`` outside which the normalised memberships of centres ``c`` are one-hot in double precision."""
    if c.size == 1:
        return float(c[0]), float(c[0])  # a single membership normalises to 1 everywhere
    big = np.finfo(float).max
    with np.errstate(over="ignore"):
        L = 800.0 * width**2 / float(np.min(np.diff(c)))
        lo, hi = float(c[0] - L), float(c[-1] + L)
    return (lo if np.isfinite(lo) else -big), (hi if np.isfinite(hi) else big)
