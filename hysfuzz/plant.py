"""n-th order SISO plants in companion form with a hysteresis input stage, paper (1)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cached_property
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ._frozen import Frozen
from ._symbolic import scalar_expression
from ._validate import finite_scalar, finite_vector, label
from .errors import ParameterError
from .hysteresis import HysteresisModel

__all__ = ["Plant"]

if TYPE_CHECKING:  # python-control is imported where used: it takes a second to import
    import control

Expr = Any  # a CasADi SX expression


class Plant(Frozen):
    r"""The plant (1): :math:`\dot x_i = x_{i+1}` (i < n), :math:`\dot x_n = F(x, t) + g(x, t)\,w(u) + d(x, t)`,
    :math:`y = x_1`, with :math:`w(u)` the output of a hysteresis model.

    Parameters
    ----------
    n : int
        Order of the plant (number of states), ``n >= 1``.
    F : callable
        ``F(x, t)``: the drift, built from a CasADi column ``x`` (n x 1) and a scalar ``t`` with CasADi
        operations (units of x_n per s).
    g : callable
        ``g(x, t)``: the control gain, > 0 (Assumption 1), built the same way.
    hysteresis : HysteresisModel
        The input stage ``u -> w`` (e.g. :class:`hysfuzz.BacklashLike`).
    disturbance : callable, optional
        ``d(x, t)``: an additive term in the last state's equation (e.g. friction, (37)).
    name : str
        Label.
    state_names : sequence of str, optional
        Names of the states (default ``x1, ..., xn``).

    Notes
    -----
    The callables are evaluated once on CasADi symbols; the resulting expressions are what the simulator,
    the linearisation and the checks use. They must therefore be written with CasADi functions
    (``casadi.sin``), not numpy ones.

    A plant is an immutable value (:class:`hysfuzz._frozen.Frozen`): its attributes cannot be assigned after
    construction, ``plant.replace(hysteresis=...)`` builds a changed copy through the constructor, and
    :attr:`key` hashes its value (the callables by the serialisation of the CasADi expressions they built).
    Expressions that hold CasADi symbols other than x and t (the parameters of a parametric build, as
    :func:`hysfuzz.sweep` makes) are detected here; the Functions are then built with ``allow_free`` (they can
    only be called on symbols, not evaluated).
    """

    def __init__(
        self,
        n: int,
        F: Callable[[Expr, Expr], Expr],
        g: Callable[[Expr, Expr], Expr],
        hysteresis: HysteresisModel,
        disturbance: Callable[[Expr, Expr], Expr] | None = None,
        *,
        name: str = "plant",
        state_names: Sequence[str] | None = None,
    ) -> None:
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise ParameterError(f"n must be a positive integer (got n={n!r})")
        if not isinstance(hysteresis, HysteresisModel):
            raise ParameterError(f"hysteresis must be a HysteresisModel (got {type(hysteresis).__name__})")
        for nm, fn in (("F", F), ("g", g)):
            if not callable(fn):
                raise ParameterError(f"{nm} must be a callable F(x, t) (got {fn!r})")
        if disturbance is not None and not callable(disturbance):
            raise ParameterError(f"disturbance must be a callable d(x, t) or None (got {disturbance!r})")
        self.n = int(n)
        self.name = label("name", name)
        self.hysteresis = hysteresis
        names = list(state_names) if state_names is not None else [f"x{i + 1}" for i in range(self.n)]
        for i, nm in enumerate(names):
            label(f"state_names[{i}]", nm)
        if len(names) != self.n:
            raise ParameterError(f"state_names must have {self.n} names (got {len(names)})")
        self.state_names = tuple(names)
        self._x = ca.SX.sym("x", self.n)
        self._t = ca.SX.sym("t")
        self._w = ca.SX.sym("w")
        self._F = self._expr("F", F)
        self._g = self._expr("g", g)
        self._d = self._expr("disturbance", disturbance) if disturbance is not None else ca.SX(0)
        # the symbols of F, g, d other than x and t (one Function instead of vertcat + symvar: cheaper)
        free = ca.Function("free", [self._x, self._t], [self._F, self._g, self._d], {"allow_free": True}).free_sx()
        self._free_symbols = tuple(str(s) for s in free)
        self._fn_opts = {"allow_free": True} if free else {}

    def _key_fields(self) -> dict[str, Any]:
        a = self._init_args
        return {"n": self.n, "F": self._F, "g": self._g, "disturbance": None if a["disturbance"] is None else self._d,
                "hysteresis": self.hysteresis, "name": self.name, "state_names": self.state_names}

    @property
    def gain_depends_on_time(self) -> bool:
        """True when g(x, t) depends on t."""
        return bool(ca.depends_on(self._g, self._t))

    @property
    def has_free_symbols(self) -> bool:
        """True when F, g or the disturbance hold CasADi symbols other than x and t (a parametric build)."""
        return bool(self._free_symbols)

    def _expr(self, what: str, fn: Callable[[Expr, Expr], Expr]) -> ca.SX:
        return scalar_expression(what, fn, self._x, self._t, of="x (n x 1) and t")

    # -- symbolic pieces -----------------------------------------------------------------------------------
    def F(self, x: Expr, t: Expr = 0.0) -> Expr:
        """F(x, t) of (1) evaluated at ``x``, ``t`` (CasADi or numeric)."""
        return self.F_function(x, t)

    def g(self, x: Expr, t: Expr = 0.0) -> Expr:
        """g(x, t) of (1) evaluated at ``x``, ``t`` (CasADi or numeric)."""
        return self.g_function(x, t)

    @cached_property
    def F_function(self) -> ca.Function:
        """CasADi Function ``(x, t) -> F`` (the disturbance excluded)."""
        return ca.Function("F", [self._x, self._t], [self._F], ["x", "t"], ["F"], self._fn_opts)

    @cached_property
    def g_function(self) -> ca.Function:
        """CasADi Function ``(x, t) -> g``."""
        return ca.Function("g", [self._x, self._t], [self._g], ["x", "t"], ["g"], self._fn_opts)

    @cached_property
    def disturbance_function(self) -> ca.Function:
        """CasADi Function ``(x, t) -> d``."""
        return ca.Function("d", [self._x, self._t], [self._d], ["x", "t"], ["d"], self._fn_opts)

    def rhs(self, x: Expr, w: Expr, t: Expr) -> Expr:
        """Right-hand side of (1) for hysteresis output ``w``: a column of n derivatives."""
        return self.rhs_function(x, w, t)

    @cached_property
    def rhs_function(self) -> ca.Function:
        """CasADi Function ``(x, w, t) -> xdot`` of (1)."""
        return self._rhs_function(self._fn_opts)

    def _rhs_function(self, opts: dict) -> ca.Function:
        xdot = ca.vertcat(self._x[1:], self._F + self._g * self._w + self._d)
        return ca.Function("plant_rhs", [self._x, self._w, self._t], [xdot], ["x", "w", "t"], ["xdot"], opts)

    def allow_free_symbols(self) -> None:
        """Deprecated no-op: free CasADi symbols (a parametric build) are detected by the constructor, which
        builds the Functions with ``allow_free`` (see the class Notes). Kept so that older callers
        (:mod:`hysfuzz.sweep`) keep working; it changes nothing."""
        return None

    def with_hysteresis(self, hysteresis: HysteresisModel) -> Plant:
        """The same plant (F, g, disturbance, name, state names) with another hysteresis input stage."""
        return Plant(
            self.n, F=lambda x, t: self.F_function(x, t), g=lambda x, t: self.g_function(x, t),
            hysteresis=hysteresis, disturbance=lambda x, t: self.disturbance_function(x, t),
            name=self.name, state_names=self.state_names,
        )

    # -- checks ----------------------------------------------------------------------------------------------
    def check_state(self, x0: Any, name: str = "x0") -> np.ndarray:
        """Return ``x0`` as a finite vector of length n, or raise ParameterError naming ``name``."""
        return finite_vector(name, x0, self.n)

    # -- linear analysis -----------------------------------------------------------------------------------
    def linearize(
        self, x0: Any | None = None, w0: float = 0.0, t0: float = 0.0, *, input: str = "w"
    ) -> control.StateSpace:
        r"""Linearisation of (1) at ``(x0, w0, t0)`` by CasADi Jacobians, as a python-control StateSpace.

        Parameters
        ----------
        x0 : array_like, optional
            Operating point (default the origin).
        w0 : float
            Hysteresis output at the operating point.
        t0 : float
            Time at which a time-varying plant is frozen (s).
        input : {"w", "u"}
            ``"w"``: the input is the hysteresis output w; ``"u"``: the input is u through the linear part
            :math:`w \approx c u` of (3) (B scaled by the hysteresis slope c).

        Returns
        -------
        control.StateSpace
            :math:`\delta\dot x = A\,\delta x + B\,\delta w`, :math:`y = x_1`; the disturbance term
            is included in A.
        """
        x0 = np.zeros(self.n) if x0 is None else self.check_state(x0)
        w0 = finite_scalar("w0", w0)
        t0 = finite_scalar("t0", t0)
        if input not in ("w", "u"):
            raise ParameterError(f"input must be 'w' or 'u' (got {input!r})")
        xdot = self.rhs_function(self._x, self._w, self._t)
        jac = ca.Function(
            "plant_jacobians", [self._x, self._w, self._t], [ca.jacobian(xdot, self._x), ca.jacobian(xdot, self._w)]
        )
        A, Bw = (np.asarray(m, dtype=float) for m in jac(x0, w0, t0))
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(Bw))):
            raise ParameterError(f"the plant is not differentiable at x0={x0.tolist()} (non-finite Jacobian)")
        if input == "u":
            Bw = Bw * self.hysteresis.slope
        C = np.zeros((1, self.n))
        C[0, 0] = 1.0
        import control

        return control.ss(A, Bw, C, np.zeros((1, 1)), inputs=[input], outputs=["y"],
                          states=list(self.state_names), name=f"{self.name}_lin")

    # -- python-control -------------------------------------------------------------------------------------
    def to_nlsys(self, *, tau: float | None = None, name: str | None = None) -> control.NonlinearIOSystem:
        r"""The plant (1) with its hysteresis as a python-control ``NonlinearIOSystem``.

        The hysteresis models are rate-independent ODEs in u (e.g. (2): :math:`\dot w = \alpha|\dot u|(cu - w)
        + B\dot u`): they need :math:`\dot u` as well as u. Two forms, chosen by ``tau``:

        * ``tau=None`` (default): **u' as a second input**. Inputs ``u`` and ``du`` (the caller gives both,
          consistently: ``du`` = du/dt), states the plant's then the hysteresis's (``h_<name>``);
        * ``tau > 0``: **the actuator of the continuous mode** (:func:`hysfuzz.simulate`,
          ``mode="continuous"``): input ``u`` is the command, a state ``u_a`` follows it,
          :math:`\tau\,\dot u_a = u - u_a`, and drives the hysteresis with :math:`\dot u_a`.

        Outputs ``y`` (= x1) and ``w`` (the hysteresis output). The right-hand side is one CasADi Function of the
        same expressions the simulator uses (:attr:`rhs_function`, the model's ``output`` and ``state_rate``),
        evaluated numerically; nothing is re-typed. The time argument is the plant's t (time-varying plants).

        Parameters
        ----------
        tau : float, optional
            Actuator time constant (s), > 0; None: u' as a second input.
        name : str, optional
            System name (default the plant's).

        Returns
        -------
        control.NonlinearIOSystem
            Usable in ``control.input_output_response`` and ``control.interconnect``. The initial state of a
            rest at ``u0``, ``omega0``: ``numpy.concatenate([x0, plant.hysteresis.initial_state(u0, omega0)])``
            (and ``[u0]`` after it with ``tau``).
        """
        name = label("name", name, optional=True)
        hy = self.hysteresis
        h = ca.SX.sym("h", hy.n_states)
        if tau is None:
            u, du = ca.SX.sym("u"), ca.SX.sym("du")
            U, X, ua, uadot = ca.vertcat(u, du), ca.vertcat(self._x, h), u, du
            inputs, extra = ["u", "du"], []
        else:
            tau = finite_scalar("tau", tau)
            if tau <= 0:
                raise ParameterError(f"tau must be positive (got tau={tau!r})")
            U, ua = ca.SX.sym("u"), ca.SX.sym("u_a")
            uadot = (U - ua) / tau
            X, inputs, extra = ca.vertcat(self._x, h, ua), ["u"], [uadot]
        w = hy.output(ua, h)
        parts = [self.rhs_function(self._x, w, self._t), hy.state_rate(ua, uadot, h), *extra]
        fn = ca.Function("plant_nlsys", [self._t, X, U], [ca.densify(ca.vertcat(*parts)),
                                                           ca.densify(ca.vertcat(self._x[0], w))])

        def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            return np.asarray(fn(t, x, u)[0], dtype=float).ravel()

        def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
            return np.asarray(fn(t, x, u)[1], dtype=float).ravel()

        states = list(self.state_names) + [f"h_{nm}" for nm in hy.state_names] + (["u_a"] if tau is not None else [])
        import control

        return control.nlsys(updfcn, outfcn, inputs=inputs, outputs=["y", "w"], states=states,
                             name=name or self.name)

    def __repr__(self) -> str:
        return f"Plant(name={self.name!r}, n={self.n}, hysteresis={self.hysteresis!r})"
