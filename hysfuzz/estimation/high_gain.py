r"""The high-gain observer of order n (Khalil), discretised by the backward (implicit) Euler rule.

Continuous form (Khalil, *Nonlinear Systems*, 3rd ed., 2002, Section 14.5; Esfandiari and Khalil 1992), for
the chain of integrators :math:`\dot x_i = x_{i+1}`, :math:`y = x_1` with no model of the last derivative
(:math:`\phi_0 = 0`):

.. math:: \dot{\hat x}_i = \hat x_{i+1} + \frac{\alpha_i}{\varepsilon^i}\,(y - \hat x_1),\quad i < n, \qquad
          \dot{\hat x}_n = \frac{\alpha_n}{\varepsilon^n}\,(y - \hat x_1),

i.e. :math:`\dot{\hat x} = (A - H C)\hat x + H y` with :math:`H_i = \alpha_i / \varepsilon^i`, where
:math:`s^n + \alpha_1 s^{n-1} + \dots + \alpha_n` is Hurwitz (default :math:`(s + 1)^n`, binomial
:math:`\alpha_i`). The error dynamics' poles are the roots of that polynomial divided by
:math:`\varepsilon` (s), the observer's speed; the estimate of :math:`y^{(i-1)}` errs by
:math:`O(\varepsilon^{n-i+1})` times a bound of :math:`y^{(n)}` and amplifies measurement noise by
:math:`O(\varepsilon^{1-i})`: the trade-off the ``docs/output-feedback.md`` table measures.

Discretisation (how hysfuzz samples it): the backward Euler rule on the sample instants,

.. math:: \hat x_k = \hat x_{k-1} + T_s\big[(A - HC)\hat x_k + H \tilde y_k\big]
          \;\Longleftrightarrow\;
          \hat x_k = \Phi\,(\hat x_{k-1} + T_s H \tilde y_k),\quad \Phi = (I - T_s (A - HC))^{-1},

so the estimate at :math:`t_k` uses the sample :math:`\tilde y_k`, and the sampled error dynamics have the
eigenvalues :math:`1 / (1 - T_s p_i)` (:math:`p_i` the continuous poles): inside the unit circle for every
:math:`T_s > 0`, so a small :math:`\varepsilon` never destabilises the discretisation (explicit Euler needs
:math:`T_s < 2\varepsilon/\alpha`-like bounds). The rule is exact on a ramp (a polynomial of degree 1): the
true state of :math:`y = a + b t` is a fixed point. Dabroom and Khalil (1999, "Discrete-time implementation of
high-gain observers for numerical differentiation", Int. J. Control 72(17)) study discrete implementations of
this observer. The estimate handed to the controller is saturated (:mod:`hysfuzz.estimation.base`).
"""

from __future__ import annotations

from math import comb
from typing import Any

import casadi as ca
import numpy as np

from .._validate import finite_vector, positive
from ..design import check_hurwitz, error_poles
from .base import SX, Estimator, _bounds, _order, chain_of_integrators

__all__ = ["HighGainObserver"]


class HighGainObserver(Estimator):
    """Khalil's high-gain observer of order n, backward-Euler sampled (module docstring).

    Parameters
    ----------
    n : int
        The plant's order.
    eps : float
        :math:`\\varepsilon > 0` (s): the poles are the roots of the alpha polynomial divided by eps.
    alpha : sequence of n floats, optional
        :math:`[\\alpha_1, \\ldots, \\alpha_n]`, with :math:`s^n + \\alpha_1 s^{n-1} + \\dots + \\alpha_n`
        Hurwitz; default the binomial coefficients of :math:`(s + 1)^n`.
    bounds : float or sequence of n floats, optional
        Saturation :math:`M_i` of the estimate handed to the controller (units of the states); None for none.
    """

    name = "high-gain"

    def __init__(self, n: int, eps: float = 0.003, alpha: Any = None, bounds: Any = None) -> None:
        self.n = _order(n)
        self.eps = positive("eps", eps)
        a = np.array([comb(self.n, i) for i in range(1, self.n + 1)], dtype=float) if alpha is None else \
            finite_vector("alpha", alpha, self.n)
        self.alpha = check_hurwitz(a)
        self.bounds = _bounds(bounds, self.n)
        self.H = self.alpha / self.eps ** np.arange(1, self.n + 1)

    def poles(self) -> np.ndarray:
        """The roots of the alpha polynomial divided by eps (1/s)."""
        return error_poles(self.alpha) / self.eps

    def matrices(self, Ts: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Gamma)`` with ``x_hat_k = Phi x_hat_{k-1} + Gamma y_k`` (module docstring)."""
        Ts = positive("sample_time", Ts)
        A, _, C = chain_of_integrators(self.n)
        H = self.H.reshape(-1, 1)
        Phi = np.linalg.inv(np.eye(self.n) - Ts * (A - H @ C))
        return Phi, Phi @ (Ts * H)

    def discrete_poles(self, Ts: float) -> np.ndarray:
        """Eigenvalues :math:`1 / (1 - T_s p_i)` of the sampled error dynamics."""
        return 1.0 / (1.0 - positive("sample_time", Ts) * self.poles())

    def step_expressions(self, q: SX, y: SX, Ts: float) -> tuple[SX, SX]:
        Phi, Gam = self.matrices(Ts)
        x_hat = ca.mtimes(ca.DM(Phi), q) + ca.DM(Gam) * y
        return x_hat, x_hat
