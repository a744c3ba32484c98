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

__all__ = ["LuenbergerObserver", "KalmanObserver"]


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


class KalmanObserver(LuenbergerObserver):
    r"""The same sampled observer with the steady-state Kalman gain (python-control :func:`control.dlqe`).

    The exactly sampled chain of integrators with a process noise on its last state and the sensor's noise,

    .. math:: x_{k+1} = A_d x_k + B\, w_k, \qquad \tilde y_k = C x_k + v_k, \qquad
              E\,w_k^2 = q, \qquad E\,v_k^2 = R,

    (B = [0, ..., 0, 1]^T) gives the discrete Riccati equation (Kalman 1960, "A new approach to linear filtering
    and prediction problems", Trans. ASME J. Basic Eng. 82; Franklin, Powell and Workman 1998, Section 9.2)

    .. math:: P = A_d P A_d^T - A_d P C^T (C P C^T + R)^{-1} C P A_d^T + q\, B B^T

    for the a-priori error covariance P. ``dlqe`` returns the predictor gain :math:`L = A_d P C^T (C P C^T +
    R)^{-1}`; the current-estimate gain of the module's form is :math:`M = A_d^{-1} L = P C^T (C P C^T + R)^{-1}`,
    and the a-posteriori covariance :math:`(I - M C) P` that of the estimate the controller reads. The
    measurement noise variance is that of the sensor, :math:`R = \sigma^2 + q_y^2/12` (its noise std σ and the
    variance of a uniform quantization error of step :math:`q_y`; :meth:`hysfuzz.Scenario.output_feedback`
    computes it). The process noise q (units of :math:`x_n^2` per sample) stands for the unknown
    :math:`v = y^{(n)}` (a disturbance, not white noise): it is the tuning knob, a larger q a faster, noisier
    observer. The gain depends on the sample time, so the observer is designed for one (``sample_time``) and
    refuses another.

    Parameters
    ----------
    n : int
        The plant's order.
    R : float
        Variance of the measurement noise (units of y squared), > 0.
    q : float
        Variance of the process noise on the last state per sample (units of :math:`x_n^2`), > 0.
    sample_time : float
        The sample time (s) the gain is designed for (the simulation's ``dt``).
    bounds : float or sequence of n floats, optional
        Saturation of the estimate handed to the controller; None for none.
    """

    name = "kalman"

    def __init__(self, n: int, R: float, q: float = 1e-4, sample_time: float = 1e-3, bounds: Any = None) -> None:
        self.n = _order(n)
        if isinstance(R, (int, float, np.floating)) and not isinstance(R, bool) and R == 0:
            raise ParameterError("the kalman observer needs a noisy or quantized sensor: R = noise_std^2 + "
                                 "quantum^2/12 must be positive (got R=0)")
        self.R = positive("R", R)
        self.q = positive("kalman_q", q)
        self.sample_time = positive("sample_time", sample_time)
        self.bounds = _bounds(bounds, self.n)
        self.pole_list = tuple(complex(p) for p in np.log(self._design()[2].astype(complex)) / self.sample_time)

    def _design(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(L, P, z)`` of ``dlqe`` at the design sample time: predictor gain, a-priori covariance, eigenvalues."""
        _, B, C = chain_of_integrators(self.n)
        Ad = transition(self.n, self.sample_time)
        L, P, z = control.dlqe(Ad, B, C, np.array([[self.q]]), np.array([[self.R]]))
        return np.asarray(L, dtype=float).reshape(-1, 1), np.asarray(P, dtype=float), np.asarray(z)

    def covariance(self) -> tuple[np.ndarray, np.ndarray]:
        """``(P_prior, P_post)``: the steady-state error covariances before and after a measurement (class
        docstring)."""
        _, _, C = chain_of_integrators(self.n)
        _, P, _ = self._design()
        M = P @ C.T / ((C @ P @ C.T).item() + self.R)
        return P, (np.eye(self.n) - M @ C) @ P

    def matrices(self, Ts: float) -> tuple[np.ndarray, np.ndarray]:
        """``(A_d, M)`` with the Kalman gain (class docstring); ``Ts`` must be the design sample time."""
        Ts = positive("sample_time", Ts)
        if not np.isclose(Ts, self.sample_time, rtol=1e-12, atol=0):
            raise ParameterError(f"the kalman observer was designed for sample_time={self.sample_time:g} s and the "
                                 f"loop samples at dt={Ts:g} s: design it for dt (sample_time=dt)")
        L, _, _ = self._design()
        Ad = transition(self.n, Ts)
        return Ad, np.linalg.solve(Ad, L)
