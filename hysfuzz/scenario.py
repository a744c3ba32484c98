"""A closed-loop scenario: plant, reference, initial state, horizon and the controllers designed for it."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._frozen import Frozen, FrozenDict, freeze_mapping
from ._validate import finite_scalar, horizon
from .controllers.base import Controller
from .controllers.limits import ActuatorLimits
from .errors import ParameterError
from .plant import Plant
from .reference import Reference

__all__ = ["Scenario"]


@dataclass(eq=False)
class Scenario(Frozen):
    """Everything a closed-loop run needs, as an immutable value a user can copy with changes.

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
        Controllers designed for this plant, by name (``"iafc"``, ``"abc"``); held as a read-only mapping.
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
    check_gain_sign : bool
        Check Assumption 1 (g > 0 on the region of interest, :func:`check_assumption1`) when the scenario is
        built (default). False skips it, to study on purpose what a wrong-signed plant does.

    Notes
    -----
    A scenario is frozen (:class:`hysfuzz._frozen.Frozen`): assigning a field, an entry of ``controllers`` or
    an element of ``x0`` raises; :meth:`replace` builds a changed copy, validated again. Assumption 1 of the
    paper (g of one sign; hysfuzz's controllers need g > 0) is checked when the scenario is built, on a grid
    over the span of the IAFC's fuzzy bases (or at x0 when there is none) and over t in [0, T]: see
    :func:`check_assumption1`.

    Examples
    --------
    >>> import hysfuzz
    >>> sc = hysfuzz.examples.example1()
    >>> sc2 = sc.replace(T=5.0)
    >>> sc3 = sc.replace(controllers={**sc.controllers, "iafc": sc.controller("iafc").replace(gamma1=50.0)})
    """

    name: str
    plant: Plant
    reference: Reference
    x0: Any
    controllers: Mapping[str, Controller] = field(default_factory=dict)
    T: float = 20.0
    u0: float = 0.0
    omega0: float = 0.0
    paper: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    u_max: float = math.inf
    du_max: float = math.inf
    adaptation_when_saturated: str = "applied"
    check_gain_sign: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.plant, Plant):
            raise ParameterError(f"plant must be a Plant (got {type(self.plant).__name__})")
        if not isinstance(self.reference, Reference):
            raise ParameterError(f"reference must be a Reference (got {type(self.reference).__name__})")
        if not isinstance(self.controllers, Mapping):
            raise ParameterError(f"controllers must be a dict of name to Controller (got {self.controllers!r})")
        if not isinstance(self.paper, Mapping):
            raise ParameterError(f"paper must be a dict (got {self.paper!r})")
        self.x0 = self.plant.check_state(self.x0, "x0")
        self.T = horizon("T", self.T)
        self.u0 = finite_scalar("u0", self.u0)
        self.omega0 = finite_scalar("omega0", self.omega0)
        lim = ActuatorLimits(self.u_max, self.du_max, self.adaptation_when_saturated)
        self.u_max, self.du_max = lim.u_max, lim.du_max
        if abs(self.u0) > self.u_max:
            raise ParameterError(f"u0 must lie within the saturation |u0| <= u_max (got u0={self.u0:g}, "
                                 f"u_max={self.u_max:g})")
        self.controllers = FrozenDict(self.controllers)
        self.paper = freeze_mapping(self.paper)
        self.validate()

    def validate(self) -> None:
        """Check every field (raises ParameterError naming the field); the constructor calls it."""
        self.reference.expressions(self.plant.n)  # raises when it gives fewer than n derivatives
        for nm, c in self.controllers.items():
            if not isinstance(c, Controller):
                raise ParameterError(f"controllers[{nm!r}] must be a Controller (got {type(c).__name__})")
            if c.n != self.plant.n:
                raise ParameterError(
                    f"controllers[{nm!r}] is designed for order {c.n} but the plant has order {self.plant.n}"
                )
        if self.check_gain_sign:
            check_assumption1(self)

    def _key_fields(self) -> dict[str, Any]:
        return {nm: getattr(self, nm) for nm in self.__dataclass_fields__}

    def controller(self, name: str) -> Controller:
        """The controller called ``name`` (ParameterError listing the known names otherwise)."""
        try:
            return self.controllers[name]
        except KeyError:
            raise ParameterError(
                f"controller must be one of {sorted(self.controllers)} for {self.name} (got {name!r})"
            ) from None

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed, built (and validated) by the constructor again."""
        unknown = set(changes) - set(self.__dataclass_fields__)
        if unknown:
            raise ParameterError(
                f"Scenario.replace got unknown field(s) {sorted(unknown)}; known: {sorted(self.__dataclass_fields__)}"
            )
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


#: points per input of the grid on which :func:`check_assumption1` evaluates g (fewer for n > 3)
ASSUMPTION1_POINTS = 21


def check_assumption1(scenario: Scenario) -> None:
    """Assumption 1 of the paper: the plant's gain g(x, t) is of one sign, here > 0, where the loop runs.

    g is evaluated on a grid: each state from the smallest to the largest fuzzy-basis centre of the scenario's
    IAFC controllers (and x0, which the grid always includes) with :data:`ASSUMPTION1_POINTS` points per input
    (fewer for n > 3, at most about 20 000 points), and t at 11 points of [0, T] (only t = 0 when g does not
    depend on t). A plant whose g has free
    CasADi symbols (a parametric build) is not checked.

    Raises
    ------
    ParameterError
        Naming where g <= 0 (or is not finite) and, if it does, that g changes sign.
    """
    plant = scenario.plant
    if plant.has_free_symbols:
        return
    n = plant.n
    x0 = np.asarray(scenario.x0, dtype=float)
    lo, hi = x0.copy(), x0.copy()
    for c in scenario.controllers.values():
        inner = getattr(c, "inner", c)
        for b in (getattr(inner, "basis_f", None), getattr(inner, "basis_g", None)):
            if b is not None and b.n_inputs == n:
                lo = np.minimum(lo, [float(ci[0]) for ci in b.centres])
                hi = np.maximum(hi, [float(ci[-1]) for ci in b.centres])
    m = max(2, min(ASSUMPTION1_POINTS, int(20000 ** (1.0 / n))))
    axes = [np.unique(np.append(np.linspace(lo[i], hi[i], m), x0[i])) for i in range(n)]
    X = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    ts = np.linspace(0.0, float(scenario.T), 11) if plant.gain_depends_on_time else np.zeros(1)
    N = X.shape[1]
    XX = np.tile(X, (1, ts.size))
    TT = np.repeat(ts, N).reshape(1, -1)
    with np.errstate(all="ignore"):
        G = np.asarray(plant.g_function.map(XX.shape[1])(XX, TT), dtype=float).ravel()
    bad = ~(np.isfinite(G) & (G > 0))
    if not bad.any():
        return
    i = int(np.argmax(bad))
    where = f"x = {XX[:, i].tolist()}, t = {float(TT[0, i]):g}"
    gi = float(G[i])
    region = f"states in {[[float(a), float(b)] for a, b in zip(lo, hi, strict=True)]}, t in [0, {float(scenario.T):g}]"
    if not np.isfinite(gi):
        raise ParameterError(f"plant {plant.name!r}: g(x, t) is not finite ({gi}) at {where} (Assumption 1 needs g "
                             f"finite and of one sign on {region})")
    pos = G[np.isfinite(G) & (G > 0)]
    if pos.size:
        j = int(np.argmax(np.isfinite(G) & (G > 0)))
        raise ParameterError(
            f"plant {plant.name!r}: g(x, t) changes sign on the region of interest ({region}): g = {gi:.4g} at "
            f"{where} but g = {float(G[j]):.4g} at x = {XX[:, j].tolist()}, t = {float(TT[0, j]):g}; Assumption 1 "
            "needs g of one sign (hysfuzz's controllers: g > 0) there"
        )
    raise ParameterError(
        f"plant {plant.name!r}: g(x, t) = {gi:.4g} <= 0 at {where} (and nowhere positive on {region}); Assumption 1 "
        "needs g > 0 (write the plant with -u, i.e. negate g and the hysteresis input, if its gain is negative)"
    )
