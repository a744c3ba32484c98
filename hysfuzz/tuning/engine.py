"""What the tuner computes, without any widget: its knobs, a design from their values, the checks, the fast run.

* :func:`knobs`: the design parameters a tuner offers for a scenario's controller, each named as a sweep names
  it (:mod:`hysfuzz.sweeps.params`: ``gamma1``, ``k[0]``, ``Q``; the scenario's ``T`` and ``u_max``);
* :func:`apply_design`: the one construction path of a tuned design, :meth:`hysfuzz.Controller.replace` and
  :meth:`hysfuzz.Scenario.replace` (a saved design file runs the same two calls);
* :func:`design_checks`: the checks shown beside the figures, from :func:`hysfuzz.design_report.design_report`;
* :class:`FastLoop`: the sampled closed loop with the tuned parameters as inputs of one compiled loop (the
  controller's own :meth:`~hysfuzz.Controller.parametric` template), so that a new value runs in milliseconds
  instead of compiling a loop per value; checked against :func:`hysfuzz.simulate` before it is used;
* :class:`Coalescer`: the latest-wins queue that drops intermediate slider positions while a run is going on.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..controllers.backstepping import AdaptiveBackstepping
from ..controllers.base import Controller
from ..controllers.iafc import IAFC
from ..design_report import design_report
from ..errors import ParameterError
from ..scenario import Scenario
from ..simulation import SimulationResult, simulate
from ..simulation.run import check_horizon
from ..simulation.sampled import _Sampled
from ..sweeps.params import controller_changes

__all__ = ["Knob", "knobs", "apply_design", "design_checks", "FastLoop", "Coalescer", "SCENARIO_FIELDS"]

#: the scenario fields a tuner moves (:meth:`hysfuzz.Scenario.replace`); the rest are controller arguments
SCENARIO_FIELDS = ("T", "u_max")
#: a log-scaled knob spans its starting value divided and multiplied by this (four decades in all)
SPAN = 100.0


@dataclass(frozen=True)
class Knob:
    """One design parameter of a tuner: its name, its starting value and the range of its slider.

    ``name`` is the controller argument as a sweep names it after ``<controller>.`` (``gamma1``, ``k[0]``,
    ``Q`` for Q = q I), or a scenario field (``T``, ``u_max``); ``log`` says the slider is logarithmic (the
    range spans decades); ``step`` is the slider's step (of log10 of the value when ``log``).
    """

    name: str
    label: str
    value: float
    lo: float
    hi: float
    log: bool
    step: float

    @property
    def field(self) -> bool:
        """True for a scenario field (``T``, ``u_max``), False for a controller argument."""
        return self.name in SCENARIO_FIELDS


def _log(name: str, label: str, v: float) -> Knob:
    v = float(v)
    if v > 0:
        return Knob(name, label, v, v / SPAN, v * SPAN, True, 0.01)
    return Knob(name, label, v, 0.0, 1.0, False, 0.001)


def knobs(scenario: Scenario, controller: str) -> list[Knob]:
    """The knobs of ``scenario``'s controller ``controller`` (an IAFC or an ABC) and of the scenario.

    IAFC: ``k[i]`` (the error polynomial (15)), ``Q`` (Q = q I of (28), when the controller's Q is a multiple of
    I), ``gamma1``, ``gamma2`` ((26)-(27)), ``direction_band``; ABC: ``c[i]``, ``gamma``, ``Gamma`` (when its
    entries are equal), ``eta``; then ``T`` (s) and ``u_max`` (when finite). Every positive value gets a log
    slider over [v / 100, 100 v].
    """
    ctrl = scenario.controller(controller)
    out: list[Knob] = []
    if isinstance(ctrl, IAFC):
        out += [_log(f"k[{i}]", f"k{i + 1}", v) for i, v in enumerate(ctrl.k)]
        Q = ctrl.Q
        if Q is not None and np.array_equal(Q, Q[0, 0] * np.eye(ctrl.n)):
            out.append(_log("Q", "q (Q = q I)", Q[0, 0]))
        out += [_log("gamma1", "gamma1", ctrl.gamma1), _log("gamma2", "gamma2", ctrl.gamma2),
                _log("direction_band", "band", ctrl.direction_band)]
    elif isinstance(ctrl, AdaptiveBackstepping):
        out += [_log(f"c[{i}]", f"c{i + 1}", v) for i, v in enumerate(ctrl.c)]
        out.append(_log("gamma", "gamma", ctrl.gamma))
        if np.all(ctrl.Gamma == ctrl.Gamma[0]):
            out.append(_log("Gamma", "Gamma", ctrl.Gamma[0]))
        out.append(_log("eta", "eta", ctrl.eta))
    else:
        raise ParameterError(f"tune needs an IAFC or an AdaptiveBackstepping controller; {controller!r} of "
                             f"{scenario.name} is a {type(ctrl).__name__}")
    T = float(scenario.T)
    out.append(Knob("T", "T (s)", T, min(1.0, T), max(5 * T, 1.0), False, 0.5))
    if math.isfinite(scenario.u_max):
        out.append(_log("u_max", "u_max", scenario.u_max))
    return out


def split_values(base: Scenario, controller: str, values: Mapping[str, float]) -> tuple[dict, dict]:
    """(controller changes, scenario fields) of knob values: the ``Controller.replace`` keywords (``k[0]`` and
    ``k[1]`` become one ``k``, :func:`hysfuzz.sweeps.params.controller_changes`) and the ``Scenario.replace``
    ones."""
    fields = {k: float(v) for k, v in values.items() if k in SCENARIO_FIELDS}
    cvals = {k: float(v) for k, v in values.items() if k not in SCENARIO_FIELDS}
    return controller_changes(base.controller(controller), cvals), fields


def apply_design(base: Scenario, controller: str, changes: Mapping[str, Any], fields: Mapping[str, Any]) -> Scenario:
    """``base`` with its controller ``controller`` replaced with ``changes`` and the scenario fields ``fields``.

    The construction path of every tuned design: :meth:`hysfuzz.Controller.replace` (every derived quantity, P
    of (28) for a new k or Q included, is derived again and checked by the constructor) and
    :meth:`hysfuzz.Scenario.replace` (Assumption 1 and the rest checked again). A refused value raises the
    constructor's own :class:`~hysfuzz.errors.ParameterError` or :class:`~hysfuzz.errors.DesignError`.
    """
    ctrl = base.controller(controller)
    if changes:
        ctrl = ctrl.replace(**changes)
    return base.replace(controllers={**base.controllers, controller: ctrl}, **fields)


def _pole(z: complex) -> str:
    return f"{z.real:.4g}" if z.imag == 0 else f"{z.real:.4g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.4g}j"


def design_checks(scenario: Scenario, controller: str) -> list[tuple[str, bool | None, str]]:
    """The checks of a design that the constructors accepted: ``(name, ok, message)``; ok None is advice.

    IAFC: the error poles (15) (Hurwitz), the eigenvalues of P (28), every check and advice of
    :func:`hysfuzz.design_report.design_report` (Assumption 1, c > B, the IAFC's c and d, the reference inside
    the bases) and the projection's bounds. ABC: its gains and Assumption 1 as the scenario checked it.
    """
    ctrl = scenario.controller(controller)
    if not isinstance(ctrl, IAFC):
        gains = ", ".join(f"{v:.4g}" for v in ctrl.c)
        return [("gains c_i > 0", bool(np.all(ctrl.c > 0)), f"c = [{gains}]"),
                ("Assumption 1 (g > 0)", True, "g > 0 on the grid of check_assumption1 (checked by the scenario)")]
    rep = design_report(scenario, controller)
    out: list[tuple[str, bool | None, str]] = []
    re = np.real(rep.poles)
    out.append(("Hurwitz (15)", bool(np.all(re < 0)), "error poles " + ", ".join(_pole(complex(z)) for z in rep.poles)))
    eig = np.linalg.eigvalsh(0.5 * (rep.P + rep.P.T))
    out.append(("P positive definite (28)", bool(eig[0] > 0), "eigenvalues of P " + ", ".join(f"{v:.4g}" for v in eig)))
    out += [(nm, ok, msg) for nm, (ok, msg) in rep.checks.items()]
    pr = ctrl.projection
    if pr is None:
        out.append(("projection bounds", None, "no projection (the paper as printed): theta is not bounded"))
    else:
        tg, tf = np.asarray(ctrl.theta_g0, dtype=float), np.asarray(ctrl.theta_f0, dtype=float)
        ok = bool(np.all(tg >= pr.eps) and (pr.M_g is None or np.linalg.norm(tg) <= pr.M_g)
                  and (pr.M_f is None or np.linalg.norm(tf) <= pr.M_f))
        out.append(("projection bounds", ok, f"eps = {pr.eps:g}, M_g = {pr.M_g}, M_f = {pr.M_f}; theta(0) "
                    + ("inside the set" if ok else "outside the set")))
    out += [(nm, None if ok else False, msg) for nm, (ok, msg) in rep.advice.items()]
    return out


class FastLoop:
    """The sampled closed loop of a design with its tuned controller arguments as inputs of one compiled loop.

    The template is the controller's own :meth:`~hysfuzz.Controller.parametric` copy with the arguments
    ``names`` (those of :meth:`~hysfuzz.Controller.parametric_shapes`; with the IAFC's ``k`` also ``Pb``, the
    last column of P (28), which the numeric construction of each design solves) as CasADi symbols; the loop is
    the sampled mode's (:mod:`hysfuzz.simulation.sampled`) compiled once. A design's values are read from its
    numerically constructed controller, so every derived quantity comes from the construction path.

    The loop is used only after it reproduced :func:`hysfuzz.simulate` of ``scenario`` exactly (every state of
    every sample); otherwise, or without a C compiler, :attr:`ok` is False and :meth:`run` returns None.
    Anything else that shapes the loop (the plant, the reference, u_max, the other arguments) must be that of
    ``scenario``: :meth:`matches` tells.

    Parameters
    ----------
    scenario : Scenario
        The design the template is made from (and checked against).
    controller : str
        The tuned controller's name.
    names : sequence of str
        Controller arguments to make loop inputs (others are left out).
    dt : float
        The sample time (s).
    reference : SimulationResult, optional
        ``simulate(scenario, controller, mode="sampled", dt=dt)`` when the caller has it already.
    """

    def __init__(self, scenario: Scenario, controller: str, names: Any, dt: float,
                 reference: SimulationResult | None = None) -> None:
        ctrl = scenario.controller(controller)
        shapes = ctrl.parametric_shapes()
        names = [nm for nm in dict.fromkeys(names) if nm in shapes and nm != "Pb"]
        if "k" in names and "Pb" in shapes:
            names.append("Pb")
        self.names, self.controller, self.dt = names, controller, float(dt)
        self.settings = {"dt": self.dt, "substeps": 4}
        self._fixed = self._structure(scenario)
        self.loop = None
        self.why = ""
        if not names:
            self.why = "no tuned argument is a loop input"
            return
        syms = {nm: ca.SX.sym(nm, int(np.prod(shapes[nm])) if shapes[nm] else 1) for nm in names}
        try:
            self.runner = _Sampled(scenario, ctrl.parametric(syms), self.settings,
                                   params=ca.vertcat(*[syms[nm] for nm in names]))
            self.loop = self.runner.compiled()
        except Exception as exc:  # noqa: BLE001 - a template that cannot be built: every run by simulate()
            self.why = f"no compiled template ({type(exc).__name__}: {exc})"
            self.loop = None
            return
        if self.loop is None:
            self.why = "no C compiler: every run by simulate()"
            return
        ref = reference if reference is not None else simulate(scenario, controller, mode="sampled", dt=self.dt)
        got = self.run(scenario)
        same = got is not None and all(np.array_equal(getattr(got, a), getattr(ref, a)) for a in ("x", "u", "z"))
        if not same:
            self.loop, self.why = None, "the compiled template did not reproduce simulate(): every run by simulate()"

    @property
    def ok(self) -> bool:
        """True when :meth:`run` runs designs on the compiled template."""
        return self.loop is not None

    def _structure(self, scenario: Scenario) -> tuple:
        """What the template fixes: everything of ``scenario`` but T and the template's inputs."""
        ctrl = scenario.controller(self.controller)
        args = {k: v for k, v in ctrl._init_args.items() if k not in self.names and not (k in ("P", "Q") and
                                                                                          "Pb" in self.names)}
        lim = scenario.limits
        return (scenario.plant.key, scenario.reference.key, None if lim is None else lim.key(),
                np.asarray(scenario.x0, dtype=float).tobytes(), scenario.u0, scenario.omega0,
                type(ctrl).__name__, _args_key(args))

    def matches(self, scenario: Scenario) -> bool:
        """True when ``scenario`` differs from the template's only in T and the template's inputs."""
        return self.ok and self._structure(scenario) == self._fixed

    def values(self, ctrl: Controller) -> np.ndarray:
        """The loop inputs of a numerically constructed controller (``Pb``: the last column of its P)."""
        parts = [np.asarray(ctrl.P, dtype=float)[:, -1] if nm == "Pb" else np.asarray(getattr(ctrl, nm), dtype=float)
                 for nm in self.names]
        return np.concatenate([np.atleast_1d(p).ravel() for p in parts])

    def run(self, scenario: Scenario) -> SimulationResult | None:
        """The sampled run of ``scenario`` on the template, or None when it fails or is flagged (then
        :func:`hysfuzz.simulate` runs it and locates the failure)."""
        if self.loop is None:
            return None
        ctrl = scenario.controller(self.controller)
        T, dt, N = check_horizon(scenario.T, self.dt)
        t = dt * np.arange(N + 1)
        X0 = np.concatenate([np.asarray(scenario.x0, dtype=float), scenario.initial_hysteresis_state(),
                             [scenario.u0], ctrl.initial_state(), self.runner.initial_aux(scenario.u0)])
        t0 = time.perf_counter()
        X, Y, acc = self.loop.run(X0, t, self.values(ctrl))
        wall = time.perf_counter() - t0
        if acc[6] >= 0 or not acc[5] <= 1e8:  # a non-finite or unbounded state: simulate() locates it
            return None
        settings = {**self.settings, "T": T}
        res = self.runner.result(X, t, settings, wall, Y)
        flagged = ctrl.failure(res.diagnostics)
        if (flagged is not None and np.any(flagged[0])) or not np.all(np.isfinite(res.u_cmd)):
            return None
        return res


def _args_key(args: Mapping[str, Any]) -> str:
    """A value key of some constructor arguments (arrays by their bytes, objects by their ``key`` or repr)."""
    parts = []
    for k in sorted(args):
        v = args[k]
        key = getattr(v, "key", None)
        if isinstance(key, (str, bytes, int, tuple)):
            parts.append(f"{k}={key!r}")
        elif v is None or isinstance(v, (bool, int, float, str)):
            parts.append(f"{k}={v!r}")
        else:
            try:
                parts.append(f"{k}={np.asarray(v, dtype=float).tobytes().hex()}")
            except (TypeError, ValueError):
                parts.append(f"{k}={v!r}")
    return ";".join(parts)


class Coalescer:
    """Run ``work(request)`` for the latest request only: requests made while a run goes on replace each other.

    :meth:`submit` records the request; when nothing runs it starts a drain with ``start(drain)`` (default: a
    daemon thread), which runs ``work`` on the latest request until none is pending. A slider dragged during a
    slow run thus runs at most twice: the run under way, then the last position; the positions in between are
    dropped (:attr:`dropped` counts them). ``start`` is injectable so tests drive the drains by hand.
    """

    def __init__(self, work: Callable[[Any], None], start: Callable[[Callable[[], None]], None] | None = None) -> None:
        self._work = work
        self._start = start or (lambda fn: threading.Thread(target=fn, daemon=True, name="hysfuzz-tune").start())
        self._lock = threading.Lock()
        self._pending: Any = None
        self._has = False
        self._running = False
        self.dropped = 0

    @property
    def busy(self) -> bool:
        """True while a drain is scheduled or running."""
        return self._running

    @property
    def pending(self) -> bool:
        """True while a request waits for the run under way to end."""
        return self._has

    def submit(self, request: Any) -> None:
        """Make ``request`` the one to run next (replacing a pending one, which is dropped)."""
        with self._lock:
            if self._has:
                self.dropped += 1
            self._pending, self._has = request, True
            if self._running:
                return
            self._running = True
        self._start(self._drain)

    def _drain(self) -> None:
        while True:
            with self._lock:
                if not self._has:
                    self._running = False
                    return
                req, self._pending, self._has = self._pending, None, False
            try:
                self._work(req)
            except BaseException:
                with self._lock:
                    self._running = False
                raise
