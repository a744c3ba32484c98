r"""What every state estimator exposes to the simulator (and, next, to the code generator).

An estimator of an order-n plant in companion form (1) turns the measured output :math:`\tilde y_k` at the
sample instants into an estimate :math:`\hat x_k` of the whole state :math:`x = [y, \dot y, \ldots,
y^{(n-1)}]`, which the controller then consumes instead of x. It has a state ``q`` of :attr:`Estimator.n_states` and one
step written once in CasADi symbols:

    (q_k, y_k) -> (x_hat_k, q_{k+1})

for a sample time :math:`T_s`. When the sensor delays the measurement by :math:`d` samples, the estimate (of
the state at :math:`t_{k-d}`) is predicted over the known delay by the chain of integrators,
:math:`\hat x_k \leftarrow e^{A d T_s} \hat x_k` (:func:`chain_of_integrators`; exact for a polynomial y of
degree < n; the standard predictor for a known measurement delay). The estimate handed to the controller is saturated,
:math:`\hat x_{k,i} \leftarrow \min(\max(\hat x_{k,i}, -M_i), M_i)` with :math:`M` = ``Estimator.bounds`` (``inf``:
none): the remedy of Khalil (Esfandiari and Khalil 1992; Khalil, *Nonlinear Systems*, 3rd ed., 2002, Section
14.5) against the peaking of a fast observer reaching the plant through the controller. The estimator's own
state is not saturated.

The simulator knows only this interface (:mod:`hysfuzz.simulation.sampled`), never a particular estimator.
"""

from __future__ import annotations

from abc import abstractmethod
from math import factorial
from typing import Any

import casadi as ca
import numpy as np

from .._frozen import Frozen
from .._validate import positive
from ..errors import ParameterError

__all__ = ["Estimator", "chain_of_integrators", "transition"]

SX = ca.SX


def chain_of_integrators(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of the chain :math:`\\dot x_i = x_{i+1}`, :math:`\\dot x_n = v`, :math:`y = x_1`."""
    A = np.diag(np.ones(n - 1), 1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    return A, B, C


def transition(n: int, h: float) -> np.ndarray:
    """:math:`e^{A h}` of the chain of integrators: :math:`h^{j-i}/(j-i)!` above the diagonal (A is nilpotent)."""
    A, _, _ = chain_of_integrators(n)
    return sum(np.linalg.matrix_power(A, j) * h**j / factorial(j) for j in range(n))


def _order(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or int(n) < 1:
        raise ParameterError(f"n (the plant's order) must be a positive integer (got n={n!r})")
    return int(n)


def _bounds(bounds: Any, n: int) -> tuple[float, ...]:
    if bounds is None:
        return (float("inf"),) * n
    try:
        b = np.asarray(bounds, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"bounds must be n positive numbers or inf (got {bounds!r})") from None
    if b.size == 1:
        b = np.full(n, float(b[0]))
    if b.size != n or np.any(np.isnan(b)) or np.any(b <= 0):
        raise ParameterError(f"bounds must be {n} positive numbers (inf for none; got bounds={bounds!r})")
    return tuple(float(v) for v in b)


class Estimator(Frozen):
    """Abstract state estimator (module docstring). Concrete ones set ``n`` and ``bounds``."""

    #: short name used by the CLI and the reports ("high-gain", "levant", "luenberger")
    name: str = "estimator"
    n: int
    bounds: tuple[float, ...]

    @property
    def n_states(self) -> int:
        """Length of the estimator's state q (default: n)."""
        return self.n

    def initial_state(self, y0: float) -> np.ndarray:
        """The estimator's state before the first sample: ``[y0, 0, ..., 0]`` (default)."""
        q = np.zeros(self.n_states)
        q[0] = float(y0)
        return q

    @abstractmethod
    def step_expressions(self, q: SX, y: SX, Ts: float) -> tuple[SX, SX]:
        """One sample: ``(x_hat, q_next)`` before the saturation (CasADi)."""

    def poles(self) -> np.ndarray | None:
        """Continuous-time poles of the estimation-error dynamics (1/s); None for a nonlinear estimator."""
        return None

    def discrete_poles(self, Ts: float) -> np.ndarray | None:
        """Eigenvalues of the sampled estimation-error dynamics at ``Ts``; None for a nonlinear estimator."""
        return None

    def saturate(self, x_hat: SX) -> SX:
        """The estimate handed to the controller, clipped to ``bounds`` (module docstring)."""
        out = []
        for i, M in enumerate(self.bounds):
            out.append(x_hat[i] if not np.isfinite(M) else ca.fmin(ca.fmax(x_hat[i], -M), M))
        return ca.vertcat(*out)

    def estimate_expressions(self, q: SX, y: SX, Ts: float, delay: int = 0) -> tuple[SX, SX]:
        """``(x_hat, q_next)``: the estimate predicted over ``delay`` samples and saturated (module docstring);
        what the simulator calls each sample."""
        Ts = positive("sample_time", Ts)
        x_hat, q_next = self.step_expressions(q, y, Ts)
        if delay:
            x_hat = ca.mtimes(ca.DM(transition(self.n, delay * Ts)), x_hat)
        return self.saturate(x_hat), q_next

    def step_function(self, sample_time: float, delay: int = 0) -> ca.Function:
        """The estimator as a CasADi Function ``(q, y) -> (x_hat, q_next)`` at ``sample_time`` (s), predicting
        over ``delay`` samples of the sensor."""
        q, y = SX.sym("q", self.n_states), SX.sym("y")
        x_hat, q_next = (ca.densify(e) for e in self.estimate_expressions(q, y, sample_time, delay))
        return ca.Function(f"{self.name.replace('-', '_')}_step", [q, y], [x_hat, q_next], ["q", "y"],
                           ["x_hat", "q_next"])

    def parameters(self) -> dict[str, Any]:
        """JSON-ready description (name and constructor arguments)."""
        def plain(v: Any) -> Any:
            if isinstance(v, (tuple, list, np.ndarray)):
                return [plain(e) for e in np.asarray(v).tolist()] if not isinstance(v, tuple) else [plain(e) for e in v]
            if isinstance(v, complex):
                return [v.real, v.imag]
            if isinstance(v, float) and not np.isfinite(v):
                return None
            return v
        return {"name": self.name, **{k: plain(v) for k, v in self._init_args.items()}}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._init_args.items())
        return f"{type(self).__name__}({args})"
