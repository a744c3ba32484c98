"""Fuzzy logic system ``theta^T xi(x)``, paper (16), (18)-(19)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..errors import ParameterError
from .basis import FuzzyBasis

__all__ = ["FuzzyApproximator"]


class FuzzyApproximator:
    """Fuzzy logic system ``theta^T xi(x)``, paper (16), (18)-(19).

    Used for ``f_hat(x | theta_f) = theta_f^T xi(x)`` (18) and
    ``g_hat(x | theta_g) = theta_g^T eta(x)`` (19).

    Parameters
    ----------
    basis : FuzzyBasis
        The fuzzy basis functions.
    theta : array_like, shape (basis.size,), optional
        Default parameter vector (output centres ``ybar^l``, in the units of the approximated
        function), rule order of the basis. If None, ``theta`` must be passed at each call.

    Raises
    ------
    ParameterError
        If ``basis`` is not a FuzzyBasis or ``theta`` has the wrong length or is not finite.
    """

    def __init__(self, basis: FuzzyBasis, theta: Any = None) -> None:
        if not isinstance(basis, FuzzyBasis):
            raise ParameterError(f"basis must be a FuzzyBasis (got {type(basis).__name__})")
        self._basis = basis
        self._theta = None if theta is None else self._check_theta(theta)

    def _check_theta(self, theta: Any) -> np.ndarray:
        m = self._basis.size
        try:
            a = np.asarray(theta, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(
                f"theta must be a vector of real numbers (got {theta!r})"
            ) from None
        if a.ndim == 2 and 1 in a.shape:
            a = a.reshape(-1)
        if a.ndim != 1:
            raise ParameterError(f"theta must be a vector of length {m} (got shape {a.shape})")
        if a.size != m:
            raise ParameterError(f"theta must have length {m} (got {a.size})")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"theta must be finite (got {a.tolist()})")
        return a

    @property
    def basis(self) -> FuzzyBasis:
        """The fuzzy basis functions."""
        return self._basis

    @property
    def size(self) -> int:
        """Number of parameters (= number of rules)."""
        return self._basis.size

    @property
    def theta(self) -> np.ndarray | None:
        """Default parameter vector (a copy), or None."""
        return None if self._theta is None else self._theta.copy()

    def _resolve(self, theta: Any) -> np.ndarray:
        if theta is None:
            if self._theta is None:
                raise ParameterError(
                    "theta must be given (got theta=None and no default theta was set)"
                )
            return self._theta
        return self._check_theta(theta)

    def __call__(self, x: Any, theta: Any = None) -> float | np.ndarray:
        """Evaluate ``theta^T xi(x)``.

        Parameters
        ----------
        x : array_like, shape (n,) or (N, n)
            Point(s) of the input space.
        theta : array_like, shape (size,), optional
            Parameter vector; the default one if None.

        Returns
        -------
        float or numpy.ndarray of shape (N,)
        """
        th = self._resolve(theta)
        xi = self._basis(x)
        out = xi @ th
        return float(out) if np.ndim(out) == 0 else out

    def symbolic(self, x: Any, theta: Any = None) -> Any:
        """CasADi expression of ``theta^T xi(x)`` (1x1).

        Parameters
        ----------
        x : casadi.SX or casadi.MX
            Input vector with ``n`` elements.
        theta : casadi.SX, casadi.MX or array_like, optional
            Parameter vector with ``size`` elements (symbolic or numeric); the default one if None.
        """
        xi = self._basis.symbolic(x)
        if isinstance(theta, (ca.SX, ca.MX)):
            m = self._basis.size
            if theta.numel() != m or not (theta.is_column() or theta.is_row()):
                raise ParameterError(f"theta must have length {m} (got shape {theta.shape})")
            return ca.dot(ca.vec(theta), xi)
        th = self._resolve(theta)
        return ca.dot(ca.DM(th.tolist()), xi)

    def __repr__(self) -> str:
        t = "None" if self._theta is None else f"<{self._theta.size} values>"
        return f"FuzzyApproximator(basis={self._basis!r}, theta={t})"
