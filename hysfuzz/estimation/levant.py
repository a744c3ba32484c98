r"""Levant's robust exact differentiator of order n - 1, in its discrete (explicit Euler) form.

Levant (2003, "Higher-order sliding modes, differentiation and output-feedback control", Int. J. Control
76(9/10), 924-941), with :math:`k = n - 1` (the derivatives :math:`y, \dot y, \ldots, y^{(n-1)}` the
controllers need) and :math:`|y^{(n)}| \le L`:

.. math::
    \dot z_0 = v_0,\quad v_0 = -\lambda_k L^{1/(k+1)} |z_0 - y|^{k/(k+1)} \operatorname{sign}(z_0 - y) + z_1,

    \dot z_i = v_i,\quad v_i = -\lambda_{k-i} L^{1/(k-i+1)} |z_i - v_{i-1}|^{(k-i)/(k-i+1)}
    \operatorname{sign}(z_i - v_{i-1}) + z_{i+1},\quad 0 < i < k,

    \dot z_k = -\lambda_0 L \operatorname{sign}(z_k - v_{k-1}),

with Levant's constants :math:`\lambda_0, \ldots, \lambda_5 = 1.1, 1.5, 2, 3, 5, 8` (enough for
:math:`k \le 5`). In continuous time :math:`z_i = y^{(i)}` exactly after a finite time. The discrete form
(Levant 2003, Section 5) samples it with the step :math:`\tau = T_s`: :math:`z(t_{j+1}) = z(t_j) + \tau\,
v(t_j)`, the :math:`v` computed from the sample :math:`\tilde y_j`. Its accuracy after the transient, with
:math:`\tilde y` = y exactly sampled, is

.. math:: |z_i - y^{(i)}| \le \mu_i L \tau^{\,k - i + 1} = \mu_i L \tau^{\,n - i},

and with a measurement noise bounded by :math:`\epsilon` (and :math:`\tau` small),
:math:`|z_i - y^{(i)}| \le \mu'_i L^{i/n} \epsilon^{(n-i)/n}`: the best possible orders (Levant 2003);
``tests/test_estimation.py`` checks both orders on a sinusoid. The estimate at :math:`t_j` is the state
:math:`z(t_j)` (built from the samples up to :math:`t_{j-1}`); the sample :math:`\tilde y_j` enters
:math:`z(t_{j+1})`. The estimate handed to the controller is saturated (:mod:`hysfuzz.estimation.base`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._validate import finite_vector, positive
from ..errors import ParameterError
from .base import SX, Estimator, _bounds, _order

__all__ = ["LevantDifferentiator", "LEVANT_LAMBDAS"]

#: Levant's (2003) constants lambda_0 .. lambda_5 for differentiators of order k <= 5
LEVANT_LAMBDAS = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)


def _signed_power(v: SX, p: float) -> SX:
    """:math:`|v|^p \\operatorname{sign}(v)`."""
    return ca.fabs(v) ** p * ca.sign(v)


class LevantDifferentiator(Estimator):
    """Levant's robust exact differentiator of order n - 1, Euler-sampled (module docstring).

    Parameters
    ----------
    n : int
        The plant's order (the differentiator's order is n - 1).
    L : float
        :math:`L > 0`, a bound of :math:`|y^{(n)}|` (units of y per s^n).
    lambdas : sequence of n floats, optional
        :math:`[\\lambda_0, \\ldots, \\lambda_{n-1}]`, > 0; default Levant's (:data:`LEVANT_LAMBDAS`, n <= 6).
    bounds : float or sequence of n floats, optional
        Saturation of the estimate handed to the controller; None for none.
    """

    name = "levant"

    def __init__(self, n: int, L: float = 10.0, lambdas: Any = None, bounds: Any = None) -> None:
        self.n = _order(n)
        self.L = positive("L", L)
        if lambdas is None:
            if self.n > len(LEVANT_LAMBDAS):
                raise ParameterError(f"lambdas must be given for n > {len(LEVANT_LAMBDAS)} (got n={self.n})")
            lam = np.array(LEVANT_LAMBDAS[: self.n])
        else:
            lam = finite_vector("lambdas", lambdas, self.n)
            if np.any(lam <= 0):
                raise ParameterError(f"lambdas must be positive (got lambdas={lam.tolist()})")
        self.lambdas = lam
        self.bounds = _bounds(bounds, self.n)

    def rates(self, z: SX, y: SX) -> SX:
        """The right-hand side :math:`v = \\dot z` of the differentiator (module docstring), CasADi."""
        k, L, lam = self.n - 1, self.L, self.lambdas
        v: list[SX] = []
        prev = y
        for i in range(k):
            p = (k - i) / (k - i + 1)
            v.append(-lam[k - i] * L ** (1.0 / (k - i + 1)) * _signed_power(z[i] - prev, p) + z[i + 1])
            prev = v[-1]
        v.append(-lam[0] * L * ca.sign(z[k] - prev))
        return ca.vertcat(*v)

    def step_expressions(self, q: SX, y: SX, Ts: float) -> tuple[SX, SX]:
        return q, q + positive("sample_time", Ts) * self.rates(q, y)
