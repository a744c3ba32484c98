r"""A linear (Luenberger) observer of the chain of integrators, discretised exactly, poles placed by python-control.

The plant (1) seen by an observer that knows nothing of F and g is the chain of integrators
:math:`\dot x = A x + B v`, :math:`y = C x` (:func:`~hysfuzz.estimation.base.chain_of_integrators`), with the
unknown :math:`v = y^{(n)}`. Sampled exactly with :math:`T_s` (zero-order hold), :math:`A_d = e^{A T_s} =
\sum_j A^j T_s^j / j!` (A is nilpotent: the sum ends at j = n - 1). The observer (Luenberger 1964, "Observing the
state of a linear system", IEEE Trans. Mil. Electron. 8(2); the current-estimate form of Franklin, Powell and
Workman, *Digital Control of Dynamic Systems*, 3rd ed., 1998, Section 8.2) is

.. math:: \hat x_{k|k} = \hat x_{k|k-1} + M(\tilde y_k - C\hat x_{k|k-1}), \qquad
          \hat x_{k+1|k} = A_d\, \hat x_{k|k}, \qquad M = A_d^{-1} L,

where L places the eigenvalues of :math:`A_d - L C` at :math:`z_i = e^{p_i T_s}`, the continuous poles
:math:`p_i` mapped by the sampling (python-control :func:`control.place` on the dual pair
:math:`(A_d^T, C^T)`; :func:`control.acker` for repeated poles, which ``place`` refuses). The controller gets
the current estimate :math:`\hat x_{k|k}`, whose error obeys :math:`e_{k+1} = (I - MC) A_d\, e_k` with the same
eigenvalues :math:`z_i`. Default poles: all at :math:`-1/\varepsilon`, those of
:class:`~hysfuzz.estimation.HighGainObserver` with its default alpha, so the two differ only in their
discretisation. The unknown :math:`v` enters the error as a disturbance (the observer is not fed a model of
the drift). The estimate handed to the controller is saturated (:mod:`hysfuzz.estimation.base`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import control
import numpy as np

from .._validate import positive
from ..errors import ParameterError
from .base import SX, Estimator, _bounds, _order, chain_of_integrators, transition

__all__ = ["LuenbergerObserver"]


def _observer_poles(poles: Any, n: int, eps: float) -> tuple[complex, ...]:
    if poles is None:
        return (complex(-1.0 / eps),) * n
    try:
        p = np.asarray(poles, dtype=complex).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"poles must be {n} numbers (got {poles!r})") from None
    if p.size != n or not np.all(np.isfinite(p)):
        raise ParameterError(f"poles must be {n} finite numbers, one per state (got poles={poles!r})")
    if np.any(p.real >= 0):
        raise ParameterError(f"poles must have negative real parts (got poles={p.tolist()})")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), rtol=1e-12, atol=0):
        raise ParameterError(f"poles must come in complex-conjugate pairs (got poles={p.tolist()})")
    return tuple(complex(v) for v in p)


class LuenbergerObserver(Estimator):
    """Luenberger observer of the chain of integrators, exactly sampled (module docstring).

    Parameters
    ----------
    n : int
        The plant's order.
    poles : sequence of n complex, optional
        Continuous-time poles :math:`p_i` (1/s) of the error dynamics (negative real parts, conjugate pairs);
        default n poles at :math:`-1/\\varepsilon`.
    eps : float
        :math:`\\varepsilon > 0` (s), used for the default poles only.
    bounds : float or sequence of n floats, optional
        Saturation of the estimate handed to the controller; None for none.
    """

    name = "luenberger"

    def __init__(self, n: int, poles: Any = None, eps: float = 0.003, bounds: Any = None) -> None:
        self.n = _order(n)
        self.eps = positive("eps", eps)
        self.pole_list = _observer_poles(poles, self.n, self.eps)
        self.bounds = _bounds(bounds, self.n)

    def poles(self) -> np.ndarray:
        return np.sort_complex(np.array(self.pole_list, dtype=complex))

    def discrete_poles(self, Ts: float) -> np.ndarray:
        """:math:`e^{p_i T_s}`."""
        return np.sort_complex(np.exp(self.poles() * positive("sample_time", Ts)))

    def matrices(self, Ts: float) -> tuple[np.ndarray, np.ndarray]:
        """``(A_d, M)`` of the sampled observer (module docstring)."""
        Ts = positive("sample_time", Ts)
        _, _, C = chain_of_integrators(self.n)
        Ad = transition(self.n, Ts)
        z = np.exp(np.array(self.pole_list) * Ts)
        repeated = len(set(np.round(z, 12).tolist())) < z.size
        K = control.acker(Ad.T, C.T, z) if repeated else control.place(Ad.T, C.T, z)
        L = np.real(np.asarray(K, dtype=complex)).reshape(1, -1).T
        return Ad, np.linalg.solve(Ad, L)

    def step_expressions(self, q: SX, y: SX, Ts: float) -> tuple[SX, SX]:
        Ad, M = self.matrices(Ts)
        x_hat = q + ca.DM(M) * (y - q[0])
        return x_hat, ca.mtimes(ca.DM(Ad), x_hat)
