"""What every controller exposes to the simulator and the code generator.

A controller of an order-n plant has a state ``z`` (its adaptive parameters, stacked in named blocks), a
control law and an adaptation law, both written once in CasADi symbols of

- ``x``: the measured plant state, a column of n;
- ``z``: the controller state;
- ``r``: the reference and its derivatives ``[y_m, y_m', ..., y_m^(n)]``, a column of n + 1;
- ``s``: the controller's estimate of sgn(du/dt), the direction the hysteresis input is moving.

The simulator (continuous and sampled modes) and the C code generator use only this interface.

How sgn(du/dt) is resolved (``docs/direction.md``): the law depends on ``s`` and ``s`` on the motion of
the law's output (an algebraic loop). hysfuzz breaks it with the *uncompensated command* ``v = law(x, z, r, 0)``,
which does not depend on ``s``: ``s`` tells on which side of a play operator p on v the command is,

    p = play(v; band),    s = sat((v - p) / width) = min(max((v - p) / width, -1), 1)

with ``band`` = :attr:`Controller.direction_band` (p lags v by the band in the direction v moves, so ``v - p``
changes sign when v retreats by the band) and ``width`` = :attr:`Controller.direction_width` <= band (a boundary
layer of the sign, the standard smoothing of a relay; 0 for the exact sign). While v moves on in one direction,
``|v - p| >= band >= width`` and ``s = +-1`` exactly, the paper's sgn(du/dt); only a reversal passes through the
layer. The same detector runs in both simulation modes and in the generated C:

- continuous: ``tau_s p' = clip(p, v - band, v + band) - p`` (a play relaxed with time constant ``tau_s``) and
  ``s = sat((v - p) / width)``;
- sampled: ``s_k = sat((v_k - p_{k-1}) / width)``, ``p_k = clip(p_{k-1}, v_k - band, v_k + band)`` (the exact
  play, the limit tau_s -> 0); the controller keeps ``m = [p, s_prev]`` as a small memory
  (:meth:`Controller.direction`).

Why a width: with the exact sign, the sampled compensation ``+- d / c`` is a relay in a feedback loop. A flip
moves u by 2 d / c at once, the measured state reacts within a sample, v retreats by more than the band and s
flips back: a limit cycle of a few samples (7631 reversals of u in 20 s on example 2, ``docs/limits.md``). In
the boundary layer the loop gain from v to u is finite, and the loop settles at an intermediate s instead, as
the continuous mode does.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from .._frozen import Frozen
from .._validate import finite_vector, positive
from ..errors import ParameterError
from .limits import ActuatorLimits

__all__ = ["Controller", "smooth_sign", "saturated_sign"]

SX = ca.SX



def saturated_sign(v: Any, width: Any) -> Any:
    """``sat(v / width) = min(max(v / width, -1), 1)`` for ``width > 0``, ``sign(v)`` for ``width == 0`` (CasADi).

    The boundary-layer sign of the direction detector (module docstring), in the continuous mode.
    """
    if isinstance(width, SX):
        return ca.if_else(width > 0, ca.fmin(ca.fmax(v / ca.if_else(width > 0, width, 1), -1), 1), ca.sign(v))
    if float(width) == 0:
        return ca.sign(v)
    return ca.fmin(ca.fmax(v / float(width), -1), 1)


def smooth_sign(v: Any, eps: float) -> Any:
    """``tanh(v / eps)`` for ``eps > 0``, ``sign(v)`` for ``eps == 0`` (CasADi or numpy)."""
    if eps == 0:
        return ca.sign(v)
    return ca.tanh(v / eps)


class Controller(Frozen):
    """Abstract controller of an order-n plant (see the module docstring for the signals).

    A controller is an immutable value (:class:`hysfuzz._frozen.Frozen`): its attributes cannot be assigned
    after construction, every derived quantity is computed by the constructor, :meth:`replace` builds a changed
    copy through the constructor and :attr:`key` is a hash of its value.
    """

    #: short name used by the CLI and the reports ("iafc", "abc")
    name: str = "controller"

    # -- what a concrete controller provides ------------------------------------------------------------
    @property
    @abstractmethod
    def n(self) -> int:
        """Order of the plant the controller is designed for."""

    @property
    @abstractmethod
    def blocks(self) -> dict[str, int]:
        """Names and sizes of the blocks of the controller state, in order (e.g. theta_f: 25, theta_g: 9)."""

    @abstractmethod
    def initial_state(self) -> np.ndarray:
        """The controller state at t = 0, a vector of :attr:`n_states`."""

    @abstractmethod
    def law(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        """The control law: the command u (units of u) as a CasADi expression."""

    @abstractmethod
    def rate(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        """The adaptation law: dz/dt as a CasADi column of :attr:`n_states`."""

    def diagnostics(self, x: SX, z: SX, r: SX, s: SX) -> dict[str, SX]:
        """Named scalar signals worth recording (e.g. the estimates f-hat, g-hat). Default: none."""
        return {}

    def project(self, z: SX) -> SX:
        """Map a controller state after a sampled (explicit Euler) step back into its admissible set.

        The continuous-time laws keep their parameters in a set through :meth:`rate` (e.g. Wang's projection);
        one Euler step can still leave it by a whole step's change. :meth:`step_function` applies this map after
        each step. Default: the identity.
        """
        return z

    def failure(self, diag: dict[str, np.ndarray]) -> tuple[np.ndarray, str] | None:
        """Given recorded diagnostics, a boolean mask of samples where the controller has failed and a hint.

        Default: never fails on its own (non-finite states are caught by the simulator).
        """
        return None

    @property
    def parameters(self) -> dict[str, Any]:
        """The design parameters, for reports and generated files."""
        return {}

    # -- derived, shared by every controller --------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Length of the controller state z."""
        return int(sum(self.blocks.values()))

    def split(self, z: Any) -> dict[str, Any]:
        """Split a controller state (vector or (N, n_states) history) into its named blocks."""
        out: dict[str, Any] = {}
        i = 0
        for nm, size in self.blocks.items():
            out[nm] = z[i : i + size] if getattr(z, "ndim", 2) == 1 or isinstance(z, SX) else z[:, i : i + size]
            i += size
        return out

    def _symbols(self) -> tuple[SX, SX, SX, SX]:
        return SX.sym("x", self.n), SX.sym("z", self.n_states), SX.sym("r", self.n + 1), SX.sym("s")

    @cached_property
    def law_function(self) -> ca.Function:
        """CasADi Function ``(x, z, r, s) -> u`` of :meth:`law`."""
        x, z, r, s = self._symbols()
        return ca.Function(f"{self.name}_law", [x, z, r, s], [ca.densify(self.law(x, z, r, s))], ["x", "z", "r", "s"],
                           ["u"])

    @cached_property
    def rate_function(self) -> ca.Function:
        """CasADi Function ``(x, z, r, s) -> zdot`` of :meth:`rate`."""
        x, z, r, s = self._symbols()
        return ca.Function(
            f"{self.name}_rate", [x, z, r, s], [ca.densify(self.rate(x, z, r, s))], ["x", "z", "r", "s"], ["zdot"]
        )

    @cached_property
    def diagnostics_function(self) -> ca.Function:
        """CasADi Function ``(x, z, r, s) -> diag`` stacking :meth:`diagnostics` (possibly empty)."""
        x, z, r, s = self._symbols()
        d = self.diagnostics(x, z, r, s)
        out = ca.vertcat(*d.values()) if d else SX(0, 1)
        return ca.Function(f"{self.name}_diagnostics", [x, z, r, s], [out], ["x", "z", "r", "s"], ["diag"])

    @property
    def diagnostic_names(self) -> tuple[str, ...]:
        """Names of the diagnostics, in the order of :attr:`diagnostics_function`'s output."""
        x, z, r, s = self._symbols()
        return tuple(self.diagnostics(x, z, r, s).keys())

    def uncompensated(self, x: SX, z: SX, r: SX) -> SX:
        """The command without the hysteresis compensation, ``v = law(x, z, r, 0)`` (module docstring)."""
        return self.law(x, z, r, SX(0) if isinstance(x, SX) else 0.0)

    #: parameters :meth:`with_symbols` may replace by CasADi symbols (read by the laws only, nothing derived);
    #: :meth:`parametric` takes every name of :meth:`parametric_shapes`
    symbolic_parameters: tuple[str, ...] = ()

    #: dead band (units of u) of the direction detector, see :meth:`direction`; 0 for the bare sign rule
    direction_band: float = 0.0

    #: width (units of u, at most the band) of the direction detector's boundary layer
    #: ``s = sat((v - p) / width)``, see :meth:`direction`; 0 for the exact sign
    direction_width: float = 0.0

    #: the signal the direction detector follows: "command" (the uncompensated command v at the measured state)
    #: or "reference" (v evaluated on the reference, x = [y_m, ..., y_m^(n-1)]), see :meth:`direction_signal`
    direction_source: str = "command"

    def direction_signal(self, x: SX, z: SX, r: SX) -> SX:
        """The signal whose motion gives sgn(du/dt), in both simulation modes and in the generated C.

        ``"command"``: :meth:`uncompensated` ``v = law(x, z, r, 0)``. ``"reference"``: the same law on the
        reference, ``law([y_m, ..., y_m^(n-1)], z, r, 0)``: what the command would be with zero tracking
        error. It does not depend on the measured state, so the closed loop's reaction to a flip of the
        compensation cannot flip it back, and it moves with the command where the tracking error is small
        (``docs/limits.md``).
        """
        if self.direction_source == "reference":
            return self.uncompensated(r[: self.n], z, r)
        return self.uncompensated(x, z, r)

    def direction(self, v: SX, m: SX) -> tuple[SX, SX]:
        r"""Sampled sgn(du/dt) from the uncompensated command ``v`` and the memory ``m = [p, s_prev]``.

        The continuous mode's detector (module docstring) at the sample times, with the exact play operator of
        half-width :math:`b` = :attr:`direction_band` and the boundary layer :math:`\varepsilon` =
        :attr:`direction_width` (:math:`0 \le \varepsilon \le b`):

        .. math:: s_k = \mathrm{sat}\big((v_k - p_{k-1}) / \varepsilon\big), \qquad
                  p_k = \min(\max(p_{k-1},\, v_k - b),\, v_k + b).

        While v moves on in one direction, :math:`|v_k - p_{k-1}| \ge b \ge \varepsilon` and ``s = +-1``; s
        passes through the layer when v retreats by about the band. With :math:`\varepsilon = 0` the sign is
        exact, ``s_k = sgn(v_k - p_{k-1})`` (``s_k = s_{k-1}`` when ``v_k = p_{k-1}``), which with a zero band is
        ``sgn(v_k - v_{k-1})``. At start ``m = [u0, 0]`` (:meth:`initial_memory`).

        ``band`` and ``width`` may be CasADi symbols (the exported C's runtime parameters); a width of 0 then
        selects the exact sign at run time.

        Returns
        -------
        (s, m_next)
        """
        band, width = self.direction_band, self.direction_width
        p_prev, s_prev = m[0], m[1]
        gap = v - p_prev
        exact = ca.if_else(gap > 0, 1, ca.if_else(gap < 0, -1, s_prev))
        if isinstance(width, SX):
            # both branches are evaluated: the divisor is kept nonzero where the exact sign is selected
            layer = ca.fmin(ca.fmax(gap / ca.if_else(width > 0, width, 1), -1), 1)
            s = ca.if_else(width > 0, layer, exact)
        elif float(width) > 0:
            s = ca.fmin(ca.fmax(gap / float(width), -1), 1)
        else:
            s = exact
        p = ca.fmin(ca.fmax(p_prev, v - band), v + band)
        return s, ca.vertcat(p, s)

    @staticmethod
    def initial_memory(u0: float = 0.0) -> np.ndarray:
        """The sampled controller's memory ``m = [p, s_prev]`` at start: the play at the input at rest, ``u0``."""
        return np.array([float(u0), 0.0])

    def rate_with_input(self, x: SX, z: SX, r: SX, s: SX, u: SX) -> SX:
        """The adaptation law fed the input ``u`` the plant receives (a clamped command, see
        :mod:`hysfuzz.controllers.limits`). Default: :meth:`rate` (laws that do not contain u)."""
        return self.rate(x, z, r, s)

    def limited_rate(self, x: SX, z: SX, r: SX, s: SX, u: SX, clamped: SX, limits: ActuatorLimits) -> SX:
        """dz/dt under actuator limits: per ``limits.adaptation``, the law fed the applied ``u``, the law as
        without limits, or zero while ``clamped`` (:mod:`hysfuzz.controllers.limits`)."""
        if limits.adaptation == "command":
            return self.rate(x, z, r, s)
        zdot = self.rate_with_input(x, z, r, s, u)
        if limits.adaptation == "freeze":
            zdot = ca.if_else(clamped, ca.DM.zeros(zdot.shape), zdot)
        return zdot

    def step_function(self, sample_time: float, limits: ActuatorLimits | None = None) -> ca.Function:
        r"""The sampled controller: ``(z, x, r, m) -> (z_next, u, m_next)`` for one sample period.

        ``m = [p, s_prev]`` is the direction memory; the command is ``u_k = law(x_k, z_k, r_k, s_k)`` with
        ``s_k`` from :meth:`direction`; the adaptation law is integrated over the period by explicit Euler,
        :math:`z_{k+1} = \Pi(z_k + T_s\,\dot z(x_k, z_k, r_k, s_k))` with :math:`\Pi` = :meth:`project` (the
        identity unless the controller bounds its state): the scheme of the simulator's ``sampled`` mode and of
        the generated C code.

        Parameters
        ----------
        sample_time : float
            Ts > 0 (s).
        limits : ActuatorLimits, optional
            Actuator limits; when given and active, the Function takes a fifth input ``u_prev`` (the value held
            over the previous sample) and returns the clamped ``u`` (:meth:`limited_step_expressions`).
        """
        Ts = positive("sample_time", sample_time)
        x, z, r, _ = self._symbols()
        m = SX.sym("m", 2)
        if limits is not None and limits.active:
            u_prev = SX.sym("u_prev")
            z_next, u, m_next = (ca.densify(e) for e in self.limited_step_expressions(z, x, r, m, Ts, limits, u_prev))
            return ca.Function(
                f"{self.name}_step", [z, x, r, m, u_prev], [z_next, u, m_next],
                ["z", "x", "r", "m", "u_prev"], ["z_next", "u", "m_next"],
            )
        z_next, u, m_next = (ca.densify(e) for e in self.step_expressions(z, x, r, m, Ts))
        return ca.Function(
            f"{self.name}_step", [z, x, r, m], [z_next, u, m_next],
            ["z", "x", "r", "m"], ["z_next", "u", "m_next"],
        )

    def step_expressions(self, z: SX, x: SX, r: SX, m: SX, Ts: float) -> tuple[SX, SX, SX]:
        """The expressions of :meth:`step_function` for given symbols: ``(z_next, u, m_next)``."""
        v = self.direction_signal(x, z, r)
        s, m_next = self.direction(v, m)
        u = self.law(x, z, r, s)
        z_next = self.project(z + Ts * self.rate(x, z, r, s))
        return z_next, u, m_next

    def limited_step_expressions(
        self, z: SX, x: SX, r: SX, m: SX, Ts: float, limits: ActuatorLimits, u_prev: SX
    ) -> tuple[SX, SX, SX]:
        """:meth:`step_expressions` under actuator limits: the held value is the command clamped by
        :meth:`ActuatorLimits.clamp_sampled` (saturation and rate, from ``u_prev``), and the adaptation law is
        :meth:`limited_rate` (fed the clamped u, the command, or frozen while clamped)."""
        v = self.direction_signal(x, z, r)
        s, m_next = self.direction(v, m)
        u, clamped = limits.clamp_sampled(self.law(x, z, r, s), u_prev, Ts)
        z_next = self.project(z + Ts * self.limited_rate(x, z, r, s, u, clamped, limits))
        return z_next, u, m_next

    # -- conveniences -----------------------------------------------------------------------------------------
    def check_state(self, z: Any, name: str = "z0") -> np.ndarray:
        """Return ``z`` as a finite vector of :attr:`n_states`, or raise ParameterError."""
        return finite_vector(name, z, self.n_states)

    # -- parametric templates (the C export's runtime parameters, the sweep's compiled loop) ------------------
    def parametric_shapes(self) -> dict[str, tuple[int, ...]]:
        """The parameters :meth:`parametric` can make CasADi symbols: name -> shape (``()`` a scalar, ``(m,)``).

        Default: none. A controller that supports parametric templates lists here every design number its laws
        read (directly or through a quantity its constructor derives from it).
        """
        return {}

    def parametric(self, symbols: Mapping[str, Any]) -> Controller:
        """A symbolic template: this controller with the parameters ``symbols`` (name -> CasADi SX) as symbols.

        The one way to turn a controller's design numbers into inputs of a parametric CasADi Function (the C
        export's runtime parameters, ``hysfuzz.codegen.parameters``; the sweep's compiled loop,
        ``hysfuzz.sweeps``). Every quantity the constructor derives from a substituted parameter is derived
        again from the symbols by the constructor's own code (:meth:`_derive`), so none can be left stale.

        Parameters
        ----------
        symbols : mapping of str to casadi.SX
            Names from :meth:`parametric_shapes`, each an SX of that shape (a scalar, or a column of m).

        Returns
        -------
        Controller
            A frozen copy for building expressions only (:meth:`law`, :meth:`rate`, :meth:`step_expressions`,
            the cached Functions, with the symbols as free variables); it has no value key and its numeric
            conveniences (e.g. :meth:`initial_state`) are not meaningful. The original is unchanged.

        Raises
        ------
        ParameterError
            For a name this controller cannot take as a symbol, a value that is not a CasADi SX, or a wrong size.
        """
        shapes = self.parametric_shapes()
        unknown = [k for k in symbols if k not in shapes]
        if unknown:
            raise ParameterError(
                f"{type(self).__name__} cannot take {unknown} as CasADi symbols; parametric parameters: "
                f"{list(shapes)}"
            )
        sym: dict[str, SX] = {}
        for k, v in symbols.items():
            if not isinstance(v, SX):
                raise ParameterError(f"parametric {k} must be a casadi.SX (got {type(v).__name__})")
            size = int(np.prod(shapes[k])) if shapes[k] else 1
            if v.shape != (size, 1):
                raise ParameterError(f"parametric {k} must be an SX of shape ({size}, 1) (got {v.shape})")
            sym[k] = v
        new = self._template()
        for nm in [nm for nm in vars(new) if isinstance(getattr(type(new), nm, None), cached_property)]:
            new.__dict__.pop(nm)
        free = ca.symvar(ca.vertcat(*sym.values())) if sym else []
        new.__dict__["_template_params"] = ca.vertcat(*free) if free else None
        new._substitute(sym)
        new._derive()
        new._freeze()
        return new

    def _substitute(self, symbols: dict[str, SX]) -> None:
        """Set the attributes of the parameters ``symbols`` (checked by :meth:`parametric`) on a template."""
        for k, v in symbols.items():
            self.__dict__[k] = v

    def _derive(self) -> None:
        """Compute the quantities derived from the parameters (the constructor's last step, and a template's)."""

    def with_symbols(self, **attrs: Any) -> Controller:
        """:meth:`parametric` restricted to :attr:`symbolic_parameters` (kept for existing callers).

        Only the attributes the laws read directly and from which the constructor derives nothing may be given
        here (the IAFC's ``gamma1``, ``gamma2``, ``c``, ``d``, ``beta``; none for the ABC); :meth:`parametric`
        takes every parameter, derived quantities included.
        """
        unknown = [k for k in attrs if k not in self.symbolic_parameters]
        if unknown:
            raise ParameterError(
                f"{type(self).__name__} cannot take {unknown} as CasADi symbols (derived quantities depend on them); "
                f"symbolic parameters: {list(self.symbolic_parameters)}; use parametric(...) instead"
            )
        return self.parametric(attrs)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, blocks={self.blocks})"
