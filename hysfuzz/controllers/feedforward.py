r"""Feed-forward hysteresis compensation: a controller whose command goes through an inverse model.

The wrapped controller's law output v is not sent to the plant directly but through a compensator, typically
the analytic inverse :math:`\Gamma^{-1}` of a Prandtl-Ishlinskii model :math:`\Gamma`
(:meth:`hysfuzz.hysteresis.PrandtlIshlinskii.inverse`), so that the hysteresis sees
:math:`u = \Gamma^{-1}[v]` and puts out :math:`w = \Gamma[\Gamma^{-1}[v]] = v` (Tan and Baras, *Automatica* 41
(2005); Kuhnen 2003). The compensator has memory, so it is part of the controller state.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._validate import finite_scalar, positive
from ..errors import ParameterError
from ..hysteresis import HysteresisModel
from .base import Controller

__all__ = ["FeedForwardCompensated"]

SX = ca.SX


class FeedForwardCompensated(Controller):
    r"""A controller followed by a hysteresis compensator: :math:`u = \Gamma^{-1}[v]`, v the controller's law.

    Parameters
    ----------
    controller : Controller
        The inner controller; its law gives v (units of w once compensated). When the compensator inverts the
        plant's hysteresis exactly, the inner controller should be designed for ``w = v`` (for the IAFC:
        ``c = 1, d = 0``).
    compensator : HysteresisModel
        The compensator, any model (e.g. ``PrandtlIshlinskii(...).inverse()``); v is its input, u its output.
    tau : float
        Continuous mode only: time constant (s) of the first-order filter :math:`\tau\dot v_f = v - v_f` whose
        output :math:`v_f` drives the compensator (its differential form needs :math:`\dot v_f`, which a
        memoryless law cannot give). The sampled mode has no filter: :math:`v_f` is the last v.
    v0 : float
        The compensator's input at t = 0 (its rest state is ``compensator.initial_state(v0)``).

    Notes
    -----
    State ``z = [z_inner, h, v_f]``: blocks of the inner controller, ``ff_h`` (the compensator state) and
    ``ff_v`` (its current input). Sampled step (:meth:`step_function`, what the simulator and the C code run):
    ``s`` from the inner controller's direction detector, ``v = inner.law(x, z_inner, r, s)``, the inner
    adaptation by explicit Euler, then
    ``h_next = compensator.exact_step(v_prev, v, h)``, ``u = compensator.output(v, h_next)``. Continuous mode:
    :meth:`law` returns ``u = compensator.output(v_f, h)`` and :meth:`rate` advances ``z_inner``, ``h`` by
    ``compensator.state_rate(v_f, v_f', h)`` and ``v_f``.
    The direction s passed to the inner controller is that of v; a compensator with increasing branches (a
    Prandtl-Ishlinskii inverse) moves u the same way.
    """

    def __init__(self, controller: Controller, compensator: HysteresisModel, *, tau: float = 1e-3,
                 v0: float = 0.0) -> None:
        if not isinstance(controller, Controller):
            raise ParameterError(f"controller must be a Controller (got {type(controller).__name__})")
        if not isinstance(compensator, HysteresisModel):
            raise ParameterError(f"compensator must be a HysteresisModel (got {type(compensator).__name__})")
        self.inner = controller
        self.compensator = compensator
        self.tau = positive("tau", tau)
        self.v0 = finite_scalar("v0", v0)
        self.name = f"{controller.name}_ff"
        clash = {"ff_h", "ff_v"} & set(controller.blocks)
        if clash:
            raise ParameterError(f"the inner controller already has blocks named {sorted(clash)}")

    # -- interface -------------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Order n of the plant (that of the inner controller)."""
        return self.inner.n

    @property
    def blocks(self) -> dict[str, int]:
        """The inner controller's blocks, then ``ff_h`` (compensator state) and ``ff_v`` (its input)."""
        return {**self.inner.blocks, "ff_h": self.compensator.n_states, "ff_v": 1}

    @property
    def parameters(self) -> dict[str, Any]:
        """The inner controller's parameters, the compensator, tau and v0."""
        return {"inner": self.inner.parameters, "compensator": repr(self.compensator), "tau": self.tau,
                "v0": self.v0}

    def initial_state(self) -> np.ndarray:
        """``[inner z(0), compensator state at v0, v0]``."""
        return np.concatenate([self.inner.initial_state(), self.compensator.initial_state(self.v0),
                               [self.v0]])

    def _parts(self, z: SX) -> tuple[SX, SX, SX]:
        ni, nh = self.inner.n_states, self.compensator.n_states
        return z[:ni], z[ni : ni + nh], z[ni + nh]

    def law(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        """The compensator's output at its current state, ``u = compensator.output(v_f, h)``."""
        _, h, vf = self._parts(z)
        return self.compensator.output(vf, h)

    @property
    def direction_band(self) -> float:  # type: ignore[override]
        """The inner controller's dead band of its sgn(du/dt) detector."""
        return self.inner.direction_band

    @property
    def direction_width(self) -> float:  # type: ignore[override]
        """The inner controller's boundary layer of its sgn(du/dt) detector."""
        return self.inner.direction_width

    @property
    def direction_source(self) -> str:  # type: ignore[override]
        """The inner controller's direction source."""
        return self.inner.direction_source

    def rate(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        """``[inner rate, compensator state_rate(v_f, v_f', h), v_f' = (v - v_f) / tau]``."""
        zi, h, vf = self._parts(z)
        v = self.inner.law(x, zi, r, s)
        vfdot = (v - vf) / self.tau
        hdot = self.compensator.state_rate(vf, vfdot, h) if self.compensator.n_states else SX(0, 1)
        return ca.vertcat(self.inner.rate(x, zi, r, s), hdot, vfdot)

    def diagnostics(self, x: SX, z: SX, r: SX, s: SX) -> dict[str, SX]:
        """The inner controller's diagnostics and ``v``, its law output (the compensator's input)."""
        zi, _, _ = self._parts(z)
        out = dict(self.inner.diagnostics(x, zi, r, s))
        out["v"] = self.inner.law(x, zi, r, s)
        return out

    def failure(self, diag: dict[str, np.ndarray]) -> tuple[np.ndarray, str] | None:
        """The inner controller's failure rule."""
        return self.inner.failure(diag)

    def step_expressions(self, z: SX, x: SX, r: SX, m: SX, Ts: float) -> tuple[SX, SX, SX]:
        """One sample ``(z_next, u, m_next)`` with the compensator inside (Notes); see
        :meth:`Controller.step_function`."""
        zi, h, v_prev = self._parts(z)
        s, m_next = self.inner.direction(self.inner.direction_signal(x, zi, r), m)
        v = self.inner.law(x, zi, r, s)
        zi_next = self.inner.project(zi + Ts * self.inner.rate(x, zi, r, s))
        h_next = self.compensator.exact_step(v_prev, v, h) if self.compensator.n_states else SX(0, 1)
        u = self.compensator.output(v, h_next)
        return ca.vertcat(zi_next, h_next, v), u, m_next

    def limited_step_expressions(
        self, z: SX, x: SX, r: SX, m: SX, Ts: float, limits: Any, u_prev: SX
    ) -> tuple[SX, SX, SX]:
        """:meth:`step_expressions` with the compensator's output clamped (saturation and rate); with
        ``adaptation="freeze"`` the inner controller's state is held while clamped (its laws do not contain
        the plant input, so ``"applied"`` and ``"command"`` coincide)."""
        z_next, u_c, m_next = self.step_expressions(z, x, r, m, Ts)
        u, clamped = limits.clamp_sampled(u_c, u_prev, Ts)
        if limits.adaptation == "freeze":
            ni = self.inner.n_states
            z_next = ca.vertcat(ca.if_else(clamped, z[:ni], z_next[:ni]), z_next[ni:])
        return z_next, u, m_next

    def __repr__(self) -> str:
        return f"FeedForwardCompensated({self.inner!r}, {self.compensator!r})"
