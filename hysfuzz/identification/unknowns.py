"""The unknowns of an identification by name, the model in them, and the scenario with the estimates.

The names are those :func:`hysfuzz.sweep` accepts for the scenario (:mod:`hysfuzz.sweeps.params`: a keyword of
the builder, ``plant.<kw>`` the same, ``x0[i]``, ``omega0``), plus the parameters of the scenario's hysteresis
model by their own names (``alpha``, ``B``, ``c`` of the backlash-like model) when the builder has no keyword
of that name. A builder keyword reaches the model in one of two ways, found by trial builds:

* the builder takes a CasADi symbol for it (example 1's ``a``; an own ``build`` that only uses it in F and g):
  the symbolic build *is* the model, every quantity derived from the keyword is derived symbolically;
* the builder takes numbers only but the keyword is passed unchanged to a hysteresis parameter (``alpha`` of an
  own ``build(alpha=1.0)`` that calls ``BacklashLike(alpha, ...)``): found by building with a changed value.

Anything else is refused before any work, with the reason.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ParameterError
from ..hysteresis import HysteresisModel
from ..plant import Plant
from ..scenario import Scenario
from ..scenario_loader import ScenarioBuilder, load_builder
from ..sweeps import params as P

__all__ = ["Source", "Unknowns", "resolve", "identified_scenario", "as_source"]

#: a controller name for :func:`hysfuzz.sweeps.params.split` that no scenario uses: identify has no
#: controller parameters, so every dotted name other than ``plant.`` is a builder keyword (and refused)
_NO_CONTROLLER = "\0"


@dataclass
class Source:
    """Where the scenario comes from: a builder (example or own function) or a fixed Scenario."""

    spec: str | None  # "example1", "path/file.py:build" or "module:build"; None for a fixed Scenario
    builder: ScenarioBuilder | None
    scenario: Scenario  # built with the builder's defaults

    def build(self, **kw: Any) -> Scenario:
        if self.builder is None:
            if kw:
                raise ParameterError(f"a fixed Scenario has no builder keywords (got {sorted(kw)})")
            return self.scenario
        return self.builder(**kw)

    @property
    def keywords(self) -> dict[str, Any]:
        """The builder's keywords with their defaults (``inspect.Parameter.empty`` where none)."""
        if self.builder is None:
            return {}
        try:
            sig = inspect.signature(self.builder.fn)
        except (TypeError, ValueError):
            return {}
        return {k: p.default for k, p in sig.parameters.items()
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}


def as_source(scenario: Any) -> Source:
    """A :class:`Source` from an example name, ``FILE.py:FUNCTION``, a ScenarioBuilder, a function or a Scenario."""
    if isinstance(scenario, Scenario):
        return Source(None, None, scenario)
    if isinstance(scenario, str):
        b = load_builder(scenario)
    elif isinstance(scenario, ScenarioBuilder):
        b = scenario
    elif callable(scenario):
        name = getattr(scenario, "__qualname__", "build")
        b = ScenarioBuilder(name, scenario, inspect.getsourcefile(scenario) if inspect.isfunction(scenario) else None,
                            name)
    else:
        raise ParameterError(f"scenario must be an example name, FILE.py:FUNCTION, a function or a Scenario "
                             f"(got {type(scenario).__name__})")
    return Source(b.spec, b, b())


@dataclass
class Unknowns:
    """The resolved unknowns: names in order, start values, and where each one acts."""

    names: list[str]
    start: np.ndarray
    kind: dict[str, str]  # "x0", "omega0", "hysteresis", "builder"
    target: dict[str, Any]  # x0: index; hysteresis: the model's parameter name; builder: the keyword
    symbols: dict[str, ca.SX] = field(default_factory=dict)

    @property
    def hysteresis_names(self) -> list[str]:
        """The names that act on the hysteresis model."""
        return [n for n in self.names if self.kind[n] == "hysteresis"]


def _accepted(src: Source, sc: Scenario) -> str:
    hy = sc.plant.hysteresis
    kws = [k for k in src.keywords if k not in ("seed",)]
    out = [f"x0[i] (i < {sc.plant.n})", "omega0", *(f"{k} (or plant.{k})" for k in kws),
           *(k for k in hy.parameters if k not in src.keywords)]
    return ", ".join(out)


def _changed_hysteresis_parameter(src: Source, k: str, v0: float) -> str | None:
    """The hysteresis parameter the builder keyword ``k`` is passed to unchanged (None if it is not one)."""
    base = src.scenario
    v1 = v0 * 1.01 + 0.01 if v0 != 0 else 0.01
    try:
        sc1 = src.build(**{k: v1})
    except Exception:
        return None
    h0, h1 = base.plant.hysteresis.parameters, sc1.plant.hysteresis.parameters
    if type(base.plant.hysteresis) is not type(sc1.plant.hysteresis) or set(h0) != set(h1):
        return None
    changed = [nm for nm in h0 if h0[nm] != h1[nm]]
    same_plant = all(ca.is_equal(getattr(base.plant, a), getattr(sc1.plant, a), 100) or
                     str(getattr(base.plant, a)) == str(getattr(sc1.plant, a)) for a in ("_F", "_g", "_d"))
    if len(changed) == 1 and abs(h1[changed[0]] - v1) <= 1e-12 * max(1.0, abs(v1)) and same_plant:
        return changed[0]
    return None


def resolve(src: Source, names: Sequence[str]) -> Unknowns:
    """Check the names and find how each one acts (module docstring); ParameterError before any work."""
    if isinstance(names, str) or not isinstance(names, Sequence) or not names:
        raise ParameterError(f"params must be a non-empty list of names (got {names!r})")
    if len(set(names)) != len(names):
        raise ParameterError(f"params names a parameter twice ({list(names)})")
    sc = src.scenario
    hy = sc.plant.hysteresis
    kws = src.keywords
    kind: dict[str, str] = {}
    target: dict[str, Any] = {}
    start: list[float] = []
    for nm in names:
        if not isinstance(nm, str):
            raise ParameterError(f"params must be names (got {nm!r})")
        runtime, _, build = P.split({nm: 0.0}, _NO_CONTROLLER)
        if runtime:
            m = P._NAME.match(nm)
            if m.group(1) == "omega0":
                kind[nm], target[nm] = "omega0", None
                start.append(sc.omega0)
                continue
            if m.group(1) == "x0" and m.group(2) is not None:
                i = int(m.group(2))
                if i >= sc.plant.n:
                    raise ParameterError(f"cannot identify {nm!r}: the plant has {sc.plant.n} states (x0[0] .. "
                                         f"x0[{sc.plant.n - 1}])")
                kind[nm], target[nm] = "x0", i
                start.append(float(sc.x0[i]))
                continue
            raise ParameterError(f"cannot identify {nm!r}: u0 is the input before the log and z0 a controller's "
                                 "state; name x0[i] for one initial state. Accepted: " + _accepted(src, sc))
        (k, _), = build.items()
        if k in kws:
            d = kws[k]
            if d is inspect.Parameter.empty or isinstance(d, bool) or not isinstance(d, (int, float)):
                raise ParameterError(f"cannot identify {nm!r}: the builder's keyword {k} has no numeric default "
                                     f"to start from (got {d!r})")
            kind[nm], target[nm] = "builder", k
            start.append(float(d))
        elif k in hy.parameters and "." not in nm:
            kind[nm], target[nm] = "hysteresis", k
            start.append(float(hy.parameters[k]))
        else:
            raise ParameterError(f"cannot identify {nm!r}: it is neither a keyword of the builder nor a parameter "
                                 f"of {type(hy).__name__}. Accepted: " + _accepted(src, sc))
    unk = Unknowns(list(names), np.asarray(start, dtype=float), kind, target)
    _classify_builder(src, unk)
    return unk


def _classify_builder(src: Source, unk: Unknowns) -> None:
    """Builder keywords: symbolic (the builder takes a CasADi symbol) or a hysteresis parameter in disguise."""
    hy_taken = {unk.target[n] for n in unk.names if unk.kind[n] == "hysteresis"}
    for nm in [n for n in unk.names if unk.kind[n] == "builder"]:
        k = unk.target[nm]
        v0 = float(unk.start[unk.names.index(nm)])
        sym = ca.SX.sym(k)
        try:
            sc = src.build(**{k: sym})
            took = isinstance(sc, Scenario) and k in sc.plant._free_symbols
        except Exception:
            took = False
        if took:
            continue
        h = _changed_hysteresis_parameter(src, k, v0)
        if h is None:
            raise ParameterError(
                f"cannot identify {nm!r}: the builder takes only numbers for {k} and {k} is not passed to a "
                "hysteresis parameter (or it does not reach the plant at all); write the builder so that F and g "
                f"accept a CasADi symbol for {k} (use casadi functions), or name the hysteresis parameter")
        if h in hy_taken:
            raise ParameterError(f"cannot identify {nm!r} and {h!r} together: both set the hysteresis's {h}")
        hy_taken.add(h)
        unk.kind[nm], unk.target[nm] = "hysteresis", h


def symbolic_model(src: Source, unk: Unknowns, p: ca.SX) -> tuple[Plant, HysteresisModel, Any, Any]:
    """The plant, hysteresis, initial plant state and omega0 in the unknowns ``p`` (one SX symbol each)."""
    syms = {nm: p[i] for i, nm in enumerate(unk.names)}
    build_kw = {unk.target[n]: syms[n] for n in unk.names if unk.kind[n] == "builder"}
    sc = src.build(**build_kw) if build_kw else src.scenario
    plant = sc.plant
    hy_vals = {unk.target[n]: syms[n] for n in unk.names if unk.kind[n] == "hysteresis"}
    hy = plant.hysteresis.parametric(hy_vals) if hy_vals else plant.hysteresis
    x0 = ca.SX(ca.DM(np.asarray(src.scenario.x0, dtype=float)))
    for n in unk.names:
        if unk.kind[n] == "x0":
            x0[unk.target[n]] = syms[n]
    omega0 = syms["omega0"] if "omega0" in syms else ca.SX(src.scenario.omega0)
    return plant, hy, x0, omega0


def rest_state(hy: HysteresisModel, u0: float, omega0: Any, symbolic_omega0: bool) -> Any:
    """The hysteresis state at rest at ``u0`` with output ``omega0``, as an expression of the unknowns.

    For a one-state model whose output is affine in its state (the backlash-like model: w = h; Bouc-Wen:
    w = a k u + (1 - a) k z) it solves output(u0, h) = omega0 for h, in the unknowns; this equals the model's
    :meth:`~hysfuzz.HysteresisModel.initial_state`. Other models take their numeric rest at the start values.
    """
    nh = hy.n_states
    hs = ca.SX.sym("h_rest", nh)
    if nh == 1:
        o = ca.SX(hy.output(u0, hs))
        J = ca.jacobian(o, hs)
        if not ca.depends_on(J, hs):
            o0 = ca.substitute(o, hs, ca.SX(0))
            return (omega0 - o0) / J
    if symbolic_omega0:
        raise ParameterError(f"cannot identify 'omega0' for {type(hy).__name__}: its rest state is not an affine "
                             "function of its output")
    return ca.SX(ca.DM(hy.initial_state(u0, float(ca.evalf(omega0)))))


def identified_scenario(scenario: Any, estimates: Mapping[str, float]) -> Scenario:
    """The scenario with the identified values: the builder called with the estimated keywords, the hysteresis
    rebuilt with its estimated parameters (``model.replace``), x0 and omega0 set.

    A controller whose ``c`` and ``d`` were the old hysteresis's slope and Lemma 1 bound (``IAFC.for_plant``) gets
    the new model's (``controller.replace(c=..., d=...)``); other controller arguments are kept as built.
    """
    src = as_source(scenario)
    unk = resolve(src, list(estimates))
    vals = {n: float(estimates[n]) for n in unk.names}
    kw = {unk.target[n]: v for n, v in vals.items() if unk.kind[n] == "builder"}
    sc = src.build(**kw) if kw else src.scenario
    changes = {unk.target[n]: v for n, v in vals.items() if unk.kind[n] == "hysteresis"}
    if changes:
        old = sc.plant.hysteresis
        new = old.replace(**changes)
        plant = sc.plant.with_hysteresis(new)
        ctrls = {}
        for name in sc.controllers:
            c = sc.controllers[name]
            a = c._init_args
            if "c" in a and "d" in a and a["c"] == old.slope and a["d"] == old.displacement_bound:
                c = c.replace(c=new.slope, d=new.displacement_bound)
            ctrls[name] = c
        sc = sc.replace(plant=plant, controllers=ctrls)
    x0 = np.array(sc.x0, dtype=float)
    rest: dict[str, Any] = {}
    for n, v in vals.items():
        if unk.kind[n] == "x0":
            x0[unk.target[n]] = v
            rest["x0"] = x0
        elif unk.kind[n] == "omega0":
            rest["omega0"] = v
    return sc.replace(**rest) if rest else sc

