r"""Actuator limits: a saturation :math:`|u| \le u_{max}` and a rate limit :math:`|\dot u| \le \dot u_{max}`.

The paper's examples bound the hysteresis input, "(7) and (8) with ... :math:`u_s = 10`", i.e.
:math:`|u| \le u_s` (the bound under which the backlash-like model (5)-(8) is written). A
:class:`ActuatorLimits` is part of a :class:`~hysfuzz.scenario.Scenario` and is applied by the simulator in both
modes, to every controller (``docs/limits.md``):

- sampled mode: the held value is clamped,
  :math:`u_k = \min(\max(u^{cmd}_k,\ \ell_k),\ h_k)` with
  :math:`\ell_k = \max(-u_{max},\ u_{k-1} - \dot u_{max} T_s)` and
  :math:`h_k = \min(u_{max},\ u_{k-1} + \dot u_{max} T_s)`; the hysteresis is driven by the clamped
  :math:`u_k` (its exact update over :math:`u_k - u_{k-1}`). It is computed as the rate clamp followed by the
  saturation clamp, which is the same value whenever :math:`|u_{k-1}| \le u_{max}` (always in a simulation)
  and keeps :math:`|u_k| \le u_{max}` when the held value lies outside the bound (the exported C's
  ``u_max`` lowered at run time below it: the saturation wins over the rate limit);
- continuous mode: an exact clamp of the actuator's target and of its rate,
  :math:`\dot u_a = \mathrm{clip}((\mathrm{clip}(u^{cmd}, \pm u_{max}) - u_a)/\tau,\ \pm\dot u_{max})`: the
  right-hand side stays Lipschitz (a clamp of smooth terms, no discontinuity), so CVODES integrates
  it; :math:`u_a` stays inside :math:`[-u_{max}, u_{max}]` to the integrator's tolerance.

Every clamp keeps a NaN (:func:`clip`): a NaN command is not turned into :math:`-u_{max}` (what C's ``fmax``
does) but reaches the state, so the run fails at that sample with the simulator's message, and the exported
C's step refuses it (``ERR_OUTPUT``, the previous command held). An infinite command is clamped to the bound of
its sign.

What the adaptive laws see while the input saturates (``adaptation``):

- ``"applied"`` (default): the laws are fed the input the plant actually receives. The IAFC's (27) multiplies
  the :math:`\theta_g` update by :math:`c\,u - \mathrm{sgn}(\dot u)\,d` where :math:`u` is the input of the
  plant in the error equation (24); with a bound that is the clamped :math:`u`, so (27) gets it. The ABC's
  laws do not contain :math:`u` (they are unchanged).
- ``"command"``: the laws see the unclamped command, as if there were no bound (the error equation then
  carries an unmodelled term :math:`c\,g\,(u - u^{cmd})`, which the adaptation tries to explain by
  drifting the estimates: "windup").
- ``"freeze"``: the standard remedy: no adaptation while the command is clamped (:math:`\dot z = 0`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca

from .._validate import positive_or_inf
from ..errors import ParameterError

__all__ = ["ActuatorLimits", "ADAPTATION_RULES"]

#: what the adaptive laws see while the input is clamped (module docstring)
ADAPTATION_RULES = ("applied", "command", "freeze")


def clip(u: Any, lo: Any, hi: Any) -> Any:
    r"""``min(max(u, lo), hi)`` that keeps a NaN: ``if_else`` selects, not ``fmin``/``fmax``.

    The clamp of every actuator limit (the paper's bound :math:`|u| \le u_s` of (5)-(8), and the rate limit).

    C's ``fmax(NaN, lo)`` is ``lo``: a saturation written with ``fmin``/``fmax`` turns a NaN command into
    ``-u_max`` (or ``+u_max``) and the run goes on with a number the controller never produced. Here a NaN
    stays NaN, so the state it enters becomes non-finite and the simulator (or the exported C's output check)
    reports the failure at that sample. An infinite command is clamped to the bound of its sign, as a saturating
    actuator would; a finite ``u`` gives exactly the ``fmin``/``fmax`` value (a ``-0.0`` comes back as ``0.0``).
    ``lo = -inf`` or ``hi = inf`` leave that side open.
    """
    return ca.if_else(u < lo, lo, ca.if_else(u > hi, hi, u))


def _maybe_finite(v: Any) -> bool:
    """False only for a numeric ``inf`` (a CasADi symbol may hold any value)."""
    return not isinstance(v, (int, float)) or math.isfinite(v)


@dataclass(frozen=True)
class ActuatorLimits:
    """Saturation and rate limit of the actuator (module docstring).

    Parameters
    ----------
    u_max : float
        Saturation: :math:`|u| \\le u_{max}` (units of u), > 0; ``inf`` for none. The paper's :math:`u_s`.
    du_max : float
        Rate limit: :math:`|\\dot u| \\le \\dot u_{max}` (units of u per s), > 0; ``inf`` for none.
    adaptation : {"applied", "command", "freeze"}
        What the adaptive laws see while the input is clamped (module docstring).
    """

    u_max: float = math.inf
    du_max: float = math.inf
    adaptation: str = "applied"

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_max", positive_or_inf("u_max", self.u_max))
        object.__setattr__(self, "du_max", positive_or_inf("du_max", self.du_max))
        if self.adaptation not in ADAPTATION_RULES:
            raise ParameterError(f"adaptation must be one of {ADAPTATION_RULES} (got {self.adaptation!r})")

    @property
    def active(self) -> bool:
        """True when some limit is finite (False: the loop is built exactly as without limits)."""
        return math.isfinite(self.u_max) or math.isfinite(self.du_max)

    def key(self) -> tuple[float, float, str]:
        """A hashable summary (for caches and reports)."""
        return (self.u_max, self.du_max, self.adaptation)

    @classmethod
    def symbolic(cls, u_max: Any, du_max: Any, adaptation: str = "applied") -> ActuatorLimits:
        """Limits whose ``u_max`` and ``du_max`` are CasADi symbols (runtime parameters of the exported C).

        Only for building expressions (:meth:`clamp_sampled` then always writes the general clamp, which is the
        identity for a limit of ``inf``); the values are not validated here (the C ``set_params`` does).
        """
        if adaptation not in ADAPTATION_RULES:
            raise ParameterError(f"adaptation must be one of {ADAPTATION_RULES} (got {adaptation!r})")
        obj = object.__new__(cls)
        for k, v in (("u_max", u_max), ("du_max", du_max), ("adaptation", adaptation)):
            object.__setattr__(obj, k, v)
        return obj

    def clamp_sampled(self, u_cmd: Any, u_prev: Any, Ts: Any) -> tuple[Any, Any]:
        """The held value ``u_k`` and a flag "clamped" (CasADi expressions) for one sample (module docstring).

        A numeric limit of ``inf`` is left out of the expressions; a symbolic one (:meth:`symbolic`) is always
        written, a clamp at ``inf`` being the identity (``u_prev -+ inf * Ts`` is ``-+inf`` for ``Ts > 0``), so both
        give the same numbers. The clamps keep a NaN command NaN (:func:`clip`): the run fails there instead of
        going on with ``-u_max``.
        """
        u = u_cmd
        if _maybe_finite(self.du_max):
            u = clip(u, u_prev - self.du_max * Ts, u_prev + self.du_max * Ts)
        if _maybe_finite(self.u_max):  # last: |u_k| <= u_max holds even from a u_prev outside the bound
            u = clip(u, -self.u_max, self.u_max)
        return u, u != u_cmd

    def clamp_target(self, u_cmd: Any) -> tuple[Any, Any]:
        """Continuous mode: the actuator's target ``clip(u_cmd, +-u_max)`` and the flag "clamped"."""
        if not math.isfinite(self.u_max):
            return u_cmd, ca.SX(0)
        u = clip(u_cmd, -self.u_max, self.u_max)
        return u, ca.fabs(u_cmd) > self.u_max

    def clamp_rate(self, uadot: Any) -> Any:
        """Continuous mode: the actuator's rate clipped to ``+-du_max``."""
        if not math.isfinite(self.du_max):
            return uadot
        return clip(uadot, -self.du_max, self.du_max)
