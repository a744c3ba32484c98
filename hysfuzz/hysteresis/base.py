r"""The interface every hysteresis model offers to a plant's input stage.

A model has internal states ``h`` (for the backlash-like model of the paper, one state: w itself; for a
Prandtl-Ishlinskii model, the outputs of its play operators; a memoryless dead zone has none), an output map
``w = output(u, h)``, a rate ``dh/dt = state_rate(u, du/dt, h)`` for continuous-time simulation, and an exact
update ``h_next = exact_step(u_prev, u_next, h)`` for a piece of input that moves monotonically from ``u_prev``
to ``u_next`` (what a zero-order hold gives). Every method accepts CasADi symbols and numpy arrays alike, so one
formula serves the simulator, the checks and the code generator; every formula is branch-free
(``if_else``/``fmax``/``fmin`` at most), so it can live inside one CasADi graph.

Sampled updates of rate-independent differential models
-------------------------------------------------------
Bouc-Wen and Duhem models are rate-independent: written with u as the independent variable on a monotone
piece of input they are ODEs :math:`dh/du = \phi(u, h, s)`, :math:`s = \mathrm{sgn}(u_{k+1} - u_k)`, and time
drops out. Where no closed form exists, :func:`rk4_in_u` integrates that ODE from :math:`u_k` to
:math:`u_{k+1}` by a fixed number M of classical RK4 steps of length :math:`(u_{k+1} - u_k)/M` (the direction
s is held over the step). The scheme is branch-free, exact when u does not move, and of order four in the
input increment: the error of one sample is about :math:`(L|\Delta u|/M)^5 M / 120` relative, L the
Lipschitz constant of :math:`\phi` in h (alpha for the backlash-like model). The models default to M = 16,
which keeps that near 2e-6 even for the sample-to-sample jumps of the sampled-mode IAFC command
(:math:`|\Delta u| \approx 2d/c \approx 1.8`), and at rounding level for smooth inputs.

Models that a plant of :class:`hysfuzz.Plant` can use, and how the IAFC sees them
--------------------------------------------------------------------------------
The IAFC (paper (20)) needs a slope c and a bound on the displacement :math:`d(u) = w - c u`
(:attr:`HysteresisModel.slope`, :attr:`HysteresisModel.displacement_bound`; ``IAFC.for_plant`` reads them).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca
import numpy as np

from .._frozen import Frozen
from .._symbolic import is_symbolic
from .._validate import finite_scalar, positive_integer
from ..errors import ParameterError

__all__ = ["HysteresisModel", "rk4_in_u", "check_path", "check_substeps"]


def check_path(u: Any, name: str = "u") -> np.ndarray:
    """Return a sampled input path as a finite 1-D float array, or raise ParameterError."""
    a = np.asarray(u, dtype=float)
    if a.ndim != 1:
        raise ParameterError(f"{name} must be a one-dimensional array of samples (got shape {a.shape})")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be finite (the input path contains NaN or inf)")
    return a


def check_substeps(substeps: Any) -> int:
    """Return ``substeps`` as an integer >= 1 (RK4 steps per sample of :func:`rk4_in_u`)."""
    return positive_integer("substeps", substeps)


def rk4_in_u(phi: Callable[[Any, Any, Any], Any], u_prev: Any, u_next: Any, h: Any, substeps: int) -> Any:
    r"""Integrate :math:`dh/du = \phi(u, h, s)` from ``u_prev`` to ``u_next`` by ``substeps`` RK4 steps.

    ``s = sgn(u_next - u_prev)`` is passed to ``phi`` and held over the step (the input moves monotonically
    between samples). Branch-free: valid for CasADi symbols and numpy values alike; returns ``h`` unchanged
    when ``u_next == u_prev``.
    """
    sym = is_symbolic(u_prev, u_next, h)
    du = u_next - u_prev
    s = ca.sign(du) if sym else np.sign(du)
    dl = du / substeps
    u = u_prev
    for _ in range(substeps):
        k1 = phi(u, h, s)
        k2 = phi(u + dl / 2, h + dl / 2 * k1, s)
        k3 = phi(u + dl / 2, h + dl / 2 * k2, s)
        k4 = phi(u + dl, h + dl * k3, s)
        h = h + dl / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        u = u + dl
    return h


class HysteresisModel(Frozen):
    """Abstract base of hysteresis models (input stage ``u -> w`` of the plant (1)).

    A concrete model sets :attr:`n_states` and :attr:`state_names` and implements :meth:`output`,
    :meth:`state_rate`, :meth:`exact_step`, :meth:`initial_state` and :attr:`parameters`; :attr:`slope` and
    :attr:`displacement_bound` are what the IAFC needs. ``n_states = 0`` (a memoryless model such as a dead
    zone) is allowed: the state is then an empty column (``casadi.SX(0, 1)`` or ``numpy.zeros(0)``), and
    the simulator carries no hysteresis state.

    A model is an immutable value (:class:`hysfuzz._frozen.Frozen`): its attributes cannot be assigned after
    construction; ``model.replace(alpha=2.0)`` builds a changed copy; :attr:`key` hashes its value.
    """

    #: number of internal states (0 for a memoryless model)
    n_states: int = 1
    #: names of the internal states
    state_names: tuple[str, ...] = ("omega",)

    @abstractmethod
    def output(self, u: Any, h: Any) -> Any:
        """Hysteresis output w for input ``u`` and internal state ``h``."""

    @abstractmethod
    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        """Time derivative of the internal state for input ``u`` moving at ``udot``."""

    @abstractmethod
    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """Internal state after the input moves monotonically from ``u_prev`` to ``u_next``."""

    @abstractmethod
    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        """Internal state at rest with input ``u0`` and output ``omega0`` (None: the model's natural rest)."""

    @property
    @abstractmethod
    def parameters(self) -> dict[str, float]:
        """The model's parameters by name."""

    @property
    def slope(self) -> float:
        """Slope c of the linear part ``w = c u + d(u)`` the controllers assume (paper (3))."""
        raise NotImplementedError

    @property
    def displacement_bound(self) -> float:
        """A bound on |d(u)| = |w - c u| once the loop is established (paper Lemma 1)."""
        raise NotImplementedError

    # -- identification (hysfuzz.identify) -------------------------------------------------------------------
    def constraints(self, values: Mapping[str, Any]) -> list[tuple[str, Any]]:
        """The physical constraints on the parameters, as ``(rule, expression)`` pairs that must be > 0.

        ``values`` maps every name of :attr:`parameters` to a number or a CasADi symbol; the identification
        (:func:`hysfuzz.identify`) hands the expressions to IPOPT as inequalities. The default is no
        constraint; a model whose constructor refuses some values states at least the same rules here
        (``tests/test_identification.py`` checks that every value the constructor refuses breaks one).
        """
        return []

    def parametric(self, values: Mapping[str, Any]) -> HysteresisModel:
        """A symbolic template of this model with some parameters replaced by ``values`` (CasADi symbols).

        The copy is not a design value (no value key, no constructor checks): it serves only to build the
        expressions of :meth:`exact_step` and :meth:`output` in the unknowns of an identification. Every name
        must be one of :attr:`parameters`.
        """
        unknown = sorted(set(values) - set(self.parameters))
        if unknown:
            raise ParameterError(f"{type(self).__name__} has no parameter {', '.join(map(repr, unknown))} "
                                 f"(its parameters: {sorted(self.parameters)})")
        new = self._template()
        new.__dict__.update(values)
        new.__dict__.pop("_step_function", None)
        new._freeze()
        return new

    # -- derived ------------------------------------------------------------------------------------------
    def _empty_state(self, *args: Any) -> Any:
        """The (empty) state column of a memoryless model, in the type of ``args``."""
        return ca.SX(0, 1) if is_symbolic(*args) else np.zeros(0)

    def step_function(self) -> ca.Function:
        """CasADi Function ``(h, u_prev, u_next) -> (h_next, w)`` of :meth:`exact_step` and :meth:`output`."""
        fn = self.__dict__.get("_step_function")
        if fn is None:
            h = ca.SX.sym("h", self.n_states)
            up, un = ca.SX.sym("u_prev"), ca.SX.sym("u_next")
            hn = ca.SX(self.exact_step(up, un, h)) if self.n_states else ca.SX(0, 1)
            w = ca.SX(self.output(un, hn))
            fn = ca.Function(f"{type(self).__name__}_step", [h, up, un], [hn, w],
                             ["h", "u_prev", "u_next"], ["h_next", "w"])
            self.__dict__["_step_function"] = fn
        return fn

    def response(self, u: Any, omega0: float | None = None) -> np.ndarray:
        """Output w along a sampled input path ``u`` (1-D array), from :meth:`initial_state` at ``u[0]``.

        Between samples the input is taken to move monotonically, and the state advances by
        :meth:`exact_step` (the same CasADi expression the sampled simulator uses, run as one ``mapaccum``).
        ``omega0`` is the output at the first sample (None: the model's rest, see :meth:`initial_state`).
        """
        u = check_path(u)
        if u.size == 0:
            return np.empty(0)
        if omega0 is not None:
            omega0 = finite_scalar("omega0", omega0)
        h0 = self.initial_state(float(u[0]), omega0)
        fn = self.step_function()
        w0 = float(fn(h0, u[0], u[0])[1])
        if u.size == 1:
            return np.array([w0])
        if self.n_states == 0:
            _, w = fn.map(u.size - 1)(np.zeros((0, u.size - 1)), u[:-1].reshape(1, -1), u[1:].reshape(1, -1))
        else:
            _, w = fn.mapaccum(u.size - 1)(h0, u[:-1].reshape(1, -1), u[1:].reshape(1, -1))
        return np.concatenate(([w0], np.asarray(w, dtype=float).reshape(-1)))

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v:g}" for k, v in self.parameters.items())
        return f"{type(self).__name__}({params})"
