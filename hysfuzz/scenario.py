"""A closed-loop scenario: plant, reference, initial state, horizon and the controllers designed for it."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validate import finite_scalar, positive
from .controllers.base import Controller
from .controllers.limits import ActuatorLimits
from .errors import ParameterError
from .plant import Plant
from .reference import Reference

__all__ = ["Scenario"]


@dataclass
class Scenario:
    """Everything a closed-loop run needs, as a plain object a user can copy and change.

    Parameters
    ----------
    name : str
        Label (e.g. ``"example1"``).
    plant : Plant
        The plant (1) with its hysteresis.
    reference : Reference
        The reference y_m(t); it must give ``plant.n`` derivatives.
    x0 : array_like
        Initial plant state (length n).
    controllers : dict of str to Controller
        Controllers designed for this plant, by name (``"iafc"``, ``"abc"``).
    T : float
        Horizon (s); the paper's figures span 0-20 s.
    u0, omega0 : float
        Initial hysteresis input and output (the paper's initial rest: 0, 0).
    paper : dict
        What the paper reports for this scenario (e.g. ``{"mse": {"iafc": 3.4384e-4, "abc": 7.5602e-4}}``).
    description : str
        One paragraph on where the scenario comes from and which choices it makes.
    u_max : float
        Actuator saturation :math:`|u| \\le u_{max}` (units of u), > 0, ``inf`` for none; the paper's
        examples bound the input by :math:`u_s = 10`. Applied in both simulation modes to every controller
        (:mod:`hysfuzz.controllers.limits`).
    du_max : float
        Actuator rate limit :math:`|\\dot u| \\le \\dot u_{max}` (units of u per s), > 0, ``inf`` for none.
    adaptation_when_saturated : {"applied", "command", "freeze"}
        What the adaptive laws see while the input is clamped (:mod:`hysfuzz.controllers.limits`).

    Examples
    --------
    >>> import hysfuzz
    >>> sc = hysfuzz.examples.example1()
    >>> sc2 = sc.replace(T=5.0)
    >>> sc2.controllers["iafc"] = sc.controller("iafc").replace(gamma1=50.0)
    """

    name: str
    plant: Plant
    reference: Reference
    x0: Any
    controllers: dict[str, Controller] = field(default_factory=dict)
    T: float = 20.0
    u0: float = 0.0
    omega0: float = 0.0
    paper: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    u_max: float = math.inf
    du_max: float = math.inf
    adaptation_when_saturated: str = "applied"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every field (raises ParameterError naming the field)."""
        if not isinstance(self.plant, Plant):
            raise ParameterError(f"plant must be a Plant (got {type(self.plant).__name__})")
        if not isinstance(self.reference, Reference):
            raise ParameterError(f"reference must be a Reference (got {type(self.reference).__name__})")
        self.x0 = self.plant.check_state(self.x0, "x0")
        self.T = positive("T", self.T)
        self.u0 = finite_scalar("u0", self.u0)
        self.omega0 = finite_scalar("omega0", self.omega0)
        lim = ActuatorLimits(self.u_max, self.du_max, self.adaptation_when_saturated)
        self.u_max, self.du_max = lim.u_max, lim.du_max
        if abs(self.u0) > self.u_max:
            raise ParameterError(f"u0 must lie within the saturation |u0| <= u_max (got u0={self.u0:g}, "
                                 f"u_max={self.u_max:g})")
        self.reference.expressions(self.plant.n)  # raises when it gives fewer than n derivatives
        for nm, c in self.controllers.items():
            if not isinstance(c, Controller):
                raise ParameterError(f"controllers[{nm!r}] must be a Controller (got {type(c).__name__})")
            if c.n != self.plant.n:
                raise ParameterError(
                    f"controllers[{nm!r}] is designed for order {c.n} but the plant has order {self.plant.n}"
                )

    def controller(self, name: str) -> Controller:
        """The controller called ``name`` (ParameterError listing the known names otherwise)."""
        try:
            return self.controllers[name]
        except KeyError:
            raise ParameterError(
                f"controller must be one of {sorted(self.controllers)} for {self.name} (got {name!r})"
            ) from None

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated again); the controllers dict is copied."""
        changes.setdefault("controllers", dict(self.controllers))
        return dataclasses.replace(self, **changes)

    @property
    def limits(self) -> ActuatorLimits | None:
        """The actuator limits as an :class:`ActuatorLimits`, or None when there are none (u_max = du_max = inf)."""
        lim = ActuatorLimits(self.u_max, self.du_max, self.adaptation_when_saturated)
        return lim if lim.active else None

    @property
    def paper_mse(self) -> dict[str, float | None]:
        """The MSEs the paper publishes, by controller name (None where it gives none)."""
        return dict(self.paper.get("mse", {}))

    def initial_hysteresis_state(self) -> np.ndarray:
        """The hysteresis state at t = 0 from ``u0`` and ``omega0``."""
        return self.plant.hysteresis.initial_state(self.u0, self.omega0)
