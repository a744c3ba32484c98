"""The linear part of the IAFC in one call: :func:`design` returns Lambda (22), the poles (15) and P of (28)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._frozen import readonly
from ..errors import DesignError
from .lyapunov import as_Q, lyapunov_P
from .poles import _b, _k, companion, error_poles, error_polynomial, feedback_gains

__all__ = ["Design", "design"]


@dataclass(frozen=True, eq=False)
class Design:
    """Result of :func:`design`: the linear part of the IAFC.

    Attributes
    ----------
    k : numpy.ndarray, shape (n,)
        Gains ``[k1, ..., kn]`` of ``s^n + k1 s^(n-1) + ... + kn`` (15).
    Lambda : numpy.ndarray, shape (n, n)
        Companion matrix (22).
    Q : numpy.ndarray, shape (n, n)
        Weight of the Lyapunov equation (28).
    P : numpy.ndarray, shape (n, n), or None
        Solution of (28); None when k is not Hurwitz (``strict=False``).
    poles : numpy.ndarray of complex, shape (n,)
        Error poles (1/s), sorted.
    hurwitz : bool
        Whether every pole has a negative real part.
    P_positive_definite : bool
        Whether P exists and is positive definite.
    """

    k: np.ndarray
    Lambda: np.ndarray
    Q: np.ndarray
    P: np.ndarray | None
    poles: np.ndarray
    hurwitz: bool
    P_positive_definite: bool

    @property
    def n(self) -> int:
        """Order of the error dynamics."""
        return int(self.k.size)

    @property
    def error_polynomial(self) -> np.ndarray:
        """``[1, k1, ..., kn]``."""
        return error_polynomial(self.k)

    @property
    def feedback_gains(self) -> np.ndarray:
        """``[kn, ..., k1]``, see :func:`feedback_gains`."""
        return feedback_gains(self.k)

    @property
    def b(self) -> np.ndarray:
        """``b = [0, ..., 0, 1]^T`` of (22), shape (n,)."""
        return _b(self.n).reshape(-1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict.

        Keys ``k``, ``Lambda``, ``Q``, ``P`` (None if absent), ``poles``, ``hurwitz``,
        ``P_positive_definite`` and ``error_polynomial``. Matrices are lists of rows; each pole is
        a ``[re, im]`` pair of floats (im = 0 for real poles).
        """
        return {
            "k": self.k.tolist(),
            "error_polynomial": self.error_polynomial.tolist(),
            "Lambda": self.Lambda.tolist(),
            "Q": self.Q.tolist(),
            "P": None if self.P is None else self.P.tolist(),
            "poles": [[float(z.real), float(z.imag)] for z in self.poles],
            "hurwitz": bool(self.hurwitz),
            "P_positive_definite": bool(self.P_positive_definite),
        }


def design(k: Any, Q: Any = 50.0, *, strict: bool = True) -> Design:
    """Design the linear part of the IAFC: Lambda (22), its poles (15) and P of (28).

    Parameters
    ----------
    k : array_like of float, shape (n,)
        Gains ``[k1, ..., kn]``; the paper's example 1 uses ``[10, 1]``.
    Q : float or array_like, shape (n, n), optional
        SPD weight of (28), scalar ``q`` meaning ``q I``. Default 50.
    strict : bool, optional
        If True (default) a non-Hurwitz k raises DesignError; if False it is reported with
        ``hurwitz=False``, ``P=None`` and ``P_positive_definite=False``.

    Returns
    -------
    Design

    Raises
    ------
    ParameterError
        If k is empty or not finite.
    DesignError
        If Q is not SPD, or (strict) k is not Hurwitz or P is not positive definite.
    """
    a = _k(k)
    L = companion(a)
    Qm = as_Q(Q, a.size)
    poles = error_poles(a)
    hurwitz = bool(np.all(poles.real < 0))
    P: np.ndarray | None = None
    pd = False
    if strict:
        P = lyapunov_P(a, Qm)
        pd = True
    elif hurwitz:
        try:
            P = lyapunov_P(a, Qm)
            pd = True
        except DesignError:  # ill-conditioned or not positive definite: no P is better than a wrong one
            P = None
            pd = False
    return Design(
        k=readonly(a),
        Lambda=readonly(L),
        Q=readonly(Qm),
        P=None if P is None else readonly(P),
        poles=readonly(poles),
        hurwitz=hurwitz,
        P_positive_definite=pd,
    )
