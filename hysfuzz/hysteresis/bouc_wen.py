r"""The Bouc-Wen hysteresis model (Bouc 1971, Wen 1976; Ikhouane and Rodellar, *Systems with Hysteresis:
Analysis, Identification and Control Using the Bouc-Wen Model*, Wiley 2007)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .._symbolic import ops
from .._validate import finite_scalar
from ..errors import ParameterError
from .base import HysteresisModel, check_substeps, rk4_in_u

__all__ = ["BoucWen"]


class BoucWen(HysteresisModel):
    r"""Bouc-Wen model:

    .. math::
        w = a\,k\,u + (1 - a)\,k\,z, \qquad
        \dot z = A\,\dot u - \beta\,|\dot u|\,|z|^{n-1} z - \gamma\,\dot u\,|z|^n .

    Parameters
    ----------
    k : float
        Stiffness (units of w per unit of u), ``k > 0``.
    a : float
        Ratio of the linear part, ``0 < a < 1``: ``a = 0`` leaves no linear part (the IAFC's c = a k would be
        0 and (20) divides by c), ``a = 1`` no hysteresis.
    A : float
        Initial slope of z in u (dimensionless), ``A > 0``.
    beta, gamma : float
        Shape parameters (units of u^-n), with ``beta + gamma > 0`` and ``beta - gamma >= 0``.
    n : float
        Sharpness of the transition, ``n >= 1``.
    substeps : int
        RK4 steps in u per sample of :meth:`exact_step` (see :func:`hysfuzz.hysteresis.base.rk4_in_u`).

    Notes
    -----
    **Constraints.** With :math:`A > 0`, :math:`\beta + \gamma > 0` and :math:`\beta - \gamma \ge 0` (class I
    of Ikhouane, Mañosa and Rodellar, "Dynamic properties of the hysteretic Bouc-Wen model", *Syst. Control
    Lett.* 56 (2007) 197-205) the model is bounded-input bounded-output stable for every initial state, the set
    :math:`|z| \le z_0 = (A / (\beta + \gamma))^{1/n}` is invariant, and the model is dissipative (passive):
    every closed loop is run clockwise in the (u, w) plane, :math:`\oint w\,du > 0`, the work a physical
    element absorbs. The other sign patterns give unbounded z for some inputs, or loops that generate energy;
    they are rejected.

    **Rate independence.** Written in u, :math:`dz/du = A - |z|^n\,(\beta\,s\,\mathrm{sgn}(z) + \gamma)` with
    :math:`s = \mathrm{sgn}(\dot u)`; :meth:`exact_step` integrates it by ``substeps`` RK4 steps over the input
    increment (error :math:`O(|\Delta u|^5)` per sample; "exact" to rounding for the sampling of a plant loop).

    **For the IAFC.** c = a k, and :math:`d(u) = (1 - a) k z` with :math:`|d| \le (1 - a) k z_0` once
    :math:`|z(0)| \le z_0`. On a long monotone excursion z tends to :math:`\mathrm{sgn}(\dot u) z_0`, so
    :math:`d \to +\mathrm{sgn}(\dot u)(1 - a) k z_0`: the sign is opposite to the paper's
    :math:`-\mathrm{sgn}(\dot u) d` of Assumption 2 (the Bouc-Wen loop is clockwise, above its linear part
    while the input rises; the paper's backlash-like loop is counter-clockwise, below it).
    """

    n_states = 1
    state_names = ("z",)

    def __init__(self, k: float, a: float, A: float = 1.0, beta: float = 0.5, gamma: float = 0.5, n: float = 1.0,
                 *, substeps: int = 16) -> None:
        k, a, A = finite_scalar("k", k), finite_scalar("a", a), finite_scalar("A", A)
        beta, gamma, n = finite_scalar("beta", beta), finite_scalar("gamma", gamma), finite_scalar("n", n)
        if k <= 0:
            raise ParameterError(f"k must be positive (got k={k:g}): the stiffness of the model")
        if not 0 < a < 1:
            raise ParameterError(f"a must lie in (0, 1) (got a={a:g}): a = 0 gives no linear part (c = a k = 0), "
                                 "a = 1 no hysteresis")
        if A <= 0:
            raise ParameterError(f"A must be positive (got A={A:g}) for a bounded, passive loop")
        if beta + gamma <= 0:
            raise ParameterError(f"beta + gamma must be positive (got beta={beta:g}, gamma={gamma:g}): "
                                 "otherwise z grows without bound under a monotone input")
        if beta - gamma < 0:
            raise ParameterError(f"beta - gamma must be non-negative (got beta={beta:g}, gamma={gamma:g}): "
                                 "otherwise the loop is not passive (class I of Ikhouane et al. 2007)")
        if n < 1:
            raise ParameterError(f"n must be at least 1 (got n={n:g})")
        self.k, self.a, self.A, self.beta, self.gamma, self.n = k, a, A, beta, gamma, n
        self.substeps = check_substeps(substeps)

    @property
    def parameters(self) -> dict[str, float]:
        """``{'k', 'a', 'A', 'beta', 'gamma', 'n'}``."""
        return {"k": self.k, "a": self.a, "A": self.A, "beta": self.beta, "gamma": self.gamma, "n": self.n}

    def constraints(self, values: Mapping[str, Any]) -> list[tuple[str, Any]]:
        """The constructor's rules (class I of Ikhouane et al. 2007, see Notes) as expressions > 0; beta -
        gamma >= 0 and n >= 1 are kept strict here (:meth:`HysteresisModel.constraints`)."""
        v = values
        return [("k > 0", v["k"]), ("a > 0", v["a"]), ("a < 1", 1 - v["a"]), ("A > 0", v["A"]),
                ("beta + gamma > 0", v["beta"] + v["gamma"]), ("beta - gamma >= 0", v["beta"] - v["gamma"]),
                ("n >= 1", v["n"] - 1)]

    @property
    def z_bound(self) -> float:
        r""":math:`z_0 = (A / (\beta + \gamma))^{1/n}`, the bound of the invariant set of z (dimensionless)."""
        return (self.A / (self.beta + self.gamma)) ** (1.0 / self.n)

    @property
    def slope(self) -> float:
        """c = a k."""
        return self.a * self.k

    @property
    def displacement_bound(self) -> float:
        """(1 - a) k z_0."""
        return (1.0 - self.a) * self.k * self.z_bound

    def _abs_pow(self, z: Any, m: Any) -> tuple[Any, Any]:
        """(|z|^(n-1) z, |z|^n)."""
        az = m.fabs(z)
        if self.n == 1.0:
            return z, az
        return az ** (self.n - 1.0) * z, az**self.n

    def output(self, u: Any, h: Any) -> Any:
        """``w = a k u + (1 - a) k z``."""
        return self.a * self.k * u + (1.0 - self.a) * self.k * h

    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        r""":math:`\dot z = A\dot u - \beta|\dot u||z|^{n-1}z - \gamma\dot u|z|^n`."""
        m = ops(u, udot, h)
        zz, zn = self._abs_pow(h, m)
        return self.A * udot - self.beta * m.fabs(udot) * zz - self.gamma * udot * zn

    def _dz_du(self, u: Any, z: Any, s: Any) -> Any:
        m = ops(u, z, s)
        zz, zn = self._abs_pow(z, m)
        return self.A - self.beta * s * zz - self.gamma * zn

    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """RK4 in u of :math:`dz/du` over the monotone step (``substeps`` steps; see Notes)."""
        return rk4_in_u(self._dz_du, u_prev, u_next, h, self.substeps)

    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        """``z = (omega0 - a k u0) / ((1 - a) k)`` (default 0); it must satisfy ``|z| <= z_0``."""
        u0 = finite_scalar("u0", u0)
        if omega0 is None:
            return np.zeros(1)
        z = (finite_scalar("omega0", omega0) - self.a * self.k * u0) / ((1.0 - self.a) * self.k)
        if abs(z) > self.z_bound * (1 + 1e-12):
            raise ParameterError(f"omega0={omega0:g} at u0={u0:g} needs |z|={abs(z):g} > z_0={self.z_bound:g}, "
                                 "outside the invariant set of the model")
        return np.array([z])
