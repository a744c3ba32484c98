"""What a sweep parameter name does, checked before any run, and the construction path of one run.

A run's parameters reach the closed loop only through the objects' construction path:

* ``x0``, ``x0[i]``, ``z0``, ``z0[i]``, ``u0``, ``omega0``: the initial plant state, controller state and
  hysteresis input / output, passed to :func:`hysfuzz.simulate` (``x0=``, ``z0=``) and
  :meth:`hysfuzz.Scenario.replace` (``u0``, ``omega0``);
* ``<controller>.<arg>`` and ``<controller>.<arg>[i]`` for every constructor argument of the swept controller
  (``abc.c``, ``abc.gamma``, ``iafc.k[0]``, ``iafc.gamma1``, ``iafc.theta_f0[3]``, ...):
  :meth:`hysfuzz.Controller.replace`, so every derived quantity is derived again;
* ``sensor.<arg>`` (``sensor.noise_std``, ``sensor.quantum``, ``sensor.delay``, ``sensor.seed``) and
  ``observer.<arg>`` (every constructor argument of the scenario's observer but its order ``n``:
  ``observer.eps``, ``observer.L``, ``observer.alpha[i]``, ...) of an output-feedback scenario:
  :meth:`hysfuzz.Scenario.replace` with the sensor or observer rebuilt by its ``replace`` (its constructor);
* anything else is a keyword of the scenario's builder: the example function's parameters (``seed``, ``a``;
  ``plant.a`` is the same as ``a``) or a key your ``build(params)`` reads.

:class:`OutputFeedback` wraps a source so that every run's scenario gets the same sensor and observer
(:meth:`hysfuzz.Scenario.output_feedback`): what ``hysfuzz sweep --measure y --observer ...`` sweeps.

:func:`check_names` refuses a name that cannot be applied, listing the names that can, before any run.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .. import examples
from ..controllers.base import Controller
from ..errors import ParameterError
from ..scenario import Scenario

__all__ = ["RUNTIME", "FEEDBACK", "OutputFeedback", "Setup", "check_names", "sweepable_names", "setup", "split",
           "split_feedback", "integer_valued"]

RUNTIME = ("x0", "z0", "u0", "omega0")
#: the prefixes of the names that set an argument of the scenario's sensor or observer (output feedback)
FEEDBACK = ("sensor", "observer")
_NAME = re.compile(r"^([A-Za-z_][A-Za-z_0-9]*)(?:\[(\d+)\])?$")


class _Tracking(dict):
    """The dict a ``build(params)`` callable receives: remembers which keys it read."""

    def __init__(self, *a: Any, **kw: Any) -> None:
        super().__init__(*a, **kw)
        self.read: set[str] = set()

    def __getitem__(self, k: Any) -> Any:
        self.read.add(k)
        return super().__getitem__(k)

    def get(self, k: Any, default: Any = None) -> Any:
        self.read.add(k)
        return super().get(k, default)

    def __contains__(self, k: Any) -> bool:
        self.read.add(k)
        return super().__contains__(k)

    def pop(self, k: Any, *default: Any) -> Any:
        self.read.add(k)
        return super().pop(k, *default)

    def __iter__(self):
        self.read.update(super().keys())
        return super().__iter__()

    def keys(self):
        self.read.update(super().keys())
        return super().keys()

    def items(self):
        self.read.update(super().keys())
        return super().items()

    def values(self):
        self.read.update(super().keys())
        return super().values()

    def copy(self) -> dict:
        self.read.update(super().keys())
        return dict(self)


def split(params: Mapping[str, Any], ctrl_name: str) -> tuple[dict, dict, dict]:
    """(runtime, controller, builder) parts of one run's parameters; names keep their ``[i]`` suffix."""
    runtime, ctrl, build = {}, {}, {}
    for k, v in params.items():
        m = _NAME.match(k)
        if m is not None and m.group(1) in RUNTIME and (m.group(2) is None or m.group(1) in ("x0", "z0")):
            runtime[k] = v
        elif k.startswith(ctrl_name + "."):
            ctrl[k[len(ctrl_name) + 1 :]] = v
        elif k.startswith("plant."):
            build[k[len("plant.") :]] = v
        else:
            build[k] = v
    return runtime, ctrl, build


def split_feedback(params: Mapping[str, Any]) -> tuple[dict, dict]:
    """(feedback, rest): the ``sensor.<arg>`` / ``observer.<arg>`` names as {"sensor": {arg: v}, "observer": {...}}
    and the other names."""
    feedback: dict[str, dict[str, Any]] = {}
    rest: dict[str, Any] = {}
    for k, v in params.items():
        head, dot, arg = k.partition(".")
        if dot and head in FEEDBACK:
            feedback.setdefault(head, {})[arg] = v
        else:
            rest[k] = v
    return feedback, rest


@dataclasses.dataclass(frozen=True)
class OutputFeedback:
    """A sweep source whose every run's scenario measures y and estimates the state: ``source`` (an example name,
    a Scenario or a ``build(params)``) with :meth:`hysfuzz.Scenario.output_feedback` of ``options`` applied."""

    source: Any
    options: tuple[tuple[str, Any], ...]

    def apply(self, sc: Scenario) -> Scenario:
        """``sc`` with the sensor and observer of :attr:`options`."""
        opts = dict(self.options)
        return sc.output_feedback(opts.pop("measure", "y"), **opts)


def unwrap(source: Any) -> Any:
    """The scenario source inside an :class:`OutputFeedback` (``source`` itself otherwise)."""
    return source.source if isinstance(source, OutputFeedback) else source


def _feedback_objects(sc: Scenario) -> dict[str, Any]:
    return {"sensor": sc.sensor, "observer": sc.observer}


def _feedback_args(obj: Any, head: str) -> list[str]:
    """The constructor arguments ``sensor.<arg>`` / ``observer.<arg>`` can set (not the observer's order n, nor
    what the sensor measures)."""
    return [a for a in obj._init_args if a not in ("n", "measured")]


def apply_feedback(sc: Scenario, feedback: Mapping[str, Mapping[str, Any]]) -> Scenario:
    """``sc`` with its sensor and observer rebuilt with the run's ``sensor.<arg>`` / ``observer.<arg>`` values
    (their ``replace``: the constructor's checks, then :meth:`hysfuzz.Scenario.replace`'s)."""
    if not feedback:
        return sc
    objs = _feedback_objects(sc)
    new = {head: objs[head].replace(**controller_changes(objs[head], args, head)) for head, args in feedback.items()}
    return sc.replace(**new)


def _vector_base(ctrl: Controller, arg: str) -> np.ndarray | None:
    """The current value of constructor argument ``arg`` as a 1-D float vector, or None if it is not one."""
    for v in (ctrl._init_args.get(arg), getattr(ctrl, arg, None)):
        if v is None or isinstance(v, (str, bytes)):
            continue
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            continue
        if a.ndim == 1:
            return a.copy()
    return None


def controller_changes(ctrl: Controller, cparams: Mapping[str, Any], prefix: str | None = None) -> dict[str, Any]:
    """The keyword arguments of ``ctrl.replace`` for a run's ``<controller>.<arg>[i]`` parameters (also of a
    sensor's or an observer's, named ``<prefix>.<arg>[i]``)."""
    prefix = ctrl.name if prefix is None else prefix
    out: dict[str, Any] = {}
    vec: dict[str, np.ndarray] = {}
    for k, v in cparams.items():
        m = _NAME.match(k)
        arg, idx = m.group(1), m.group(2)
        if idx is None:
            out[arg] = v
            continue
        if arg not in vec:
            vec[arg] = _vector_base(ctrl, arg)
        vec[arg][int(idx)] = float(v)
    for arg, a in vec.items():
        if arg in out:
            raise ParameterError(f"{prefix}.{arg} and {prefix}.{arg}[i] cannot be swept together")
        out[arg] = a
    return out


def build(source: Any, build_kw: Mapping[str, Any], ctrl_name: str) -> Scenario:
    """The scenario of a run: the example builder, the fixed Scenario, or ``build(params)`` (with the sensor and
    observer of an :class:`OutputFeedback` source)."""
    if isinstance(source, OutputFeedback):
        return source.apply(build(source.source, build_kw, ctrl_name))
    if isinstance(source, str):
        return examples.get(source, **build_kw)
    if isinstance(source, Scenario):
        if build_kw:
            raise ParameterError(
                f"a fixed Scenario takes only x0[i], z0[i], u0, omega0 and {ctrl_name}.<arg> parameters "
                f"(got {sorted(build_kw)}); pass an example name or a build(params) -> Scenario callable"
            )
        return source
    sc = source(dict(build_kw))
    if not isinstance(sc, Scenario):
        raise ParameterError(f"build(params) must return a Scenario (got {type(sc).__name__})")
    return sc


@dataclasses.dataclass
class Setup:
    """One run, built through the construction path: its scenario, controller and initial state."""

    scenario: Scenario  # with the run's u0, omega0
    controller: Controller
    x0: np.ndarray
    z0: np.ndarray
    build_kw: dict[str, Any]
    changes: dict[str, Any]  # the keyword arguments given to Controller.replace
    #: the run's sensor.<arg> / observer.<arg> values ({"sensor": {arg: v}, ...}; empty when none is swept)
    feedback: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def X0(self) -> np.ndarray:
        """The closed loop's initial state [x0, hysteresis state, u0, z0] (simulate's layout)."""
        sc = self.scenario
        return np.concatenate([self.x0, sc.initial_hysteresis_state(), [sc.u0], self.z0])

    def resolved(self, source: Any) -> dict[str, Any]:
        """The full parameter set of the run (JSON-ready): builder arguments, controller arguments, initial state,
        and the sensor and observer of an output-feedback scenario."""
        source = unwrap(source)
        if isinstance(source, str):
            bkw = dict(_defaults(examples.EXAMPLES[source]))
            bkw.update(self.build_kw)
        else:
            bkw = dict(self.build_kw)
        out = {
            "scenario": self.scenario.name, "build": jsonable(bkw),
            "controller": {"name": self.controller.name, **jsonable(dict(self.controller._init_args))},
            "x0": self.x0.tolist(), "z0": self.z0.tolist(), "u0": self.scenario.u0,
            "omega0": self.scenario.omega0,
        }
        if self.scenario.observer is not None:
            out["sensor"] = self.scenario.sensor.parameters()
            out["observer"] = self.scenario.observer.parameters()
        return out


@functools.cache
def _defaults(builder: Callable[..., Any]) -> tuple[tuple[str, Any], ...]:
    """An example builder's keyword defaults (name, value), by the function itself."""
    sig = inspect.signature(builder)
    return tuple((k, p.default) for k, p in sig.parameters.items() if p.default is not inspect.Parameter.empty)


def jsonable(v: Any) -> Any:
    """``v`` as JSON values: numbers, lists, dicts, strings (objects by their ``parameters`` or their name)."""
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Mapping):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {"type": type(v).__name__, **jsonable(dataclasses.asdict(v))}
    if callable(v) and hasattr(v, "__qualname__"):
        return f"{getattr(v, '__module__', '?')}.{v.__qualname__}"
    params = getattr(v, "parameters", None)
    if isinstance(params, Mapping):
        return {"type": type(v).__name__, **jsonable(dict(params))}
    return f"{type(v).__name__}"


def _initial(sc: Scenario, ctrl: Controller, runtime: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, dict]:
    x0 = np.array(sc.x0, dtype=float)
    z0 = np.array(ctrl.initial_state(), dtype=float)
    rest: dict[str, float] = {}
    for k, v in runtime.items():
        m = _NAME.match(k)
        nm, idx = m.group(1), m.group(2)
        if nm in ("u0", "omega0"):
            rest[nm] = float(v)
            continue
        vec = x0 if nm == "x0" else z0
        if idx is None:
            a = np.asarray(v, dtype=float).reshape(-1)
            if a.size != vec.size:
                raise ParameterError(f"{k} must have {vec.size} entries (got {a.size})")
            vec[:] = a
        else:
            vec[int(idx)] = float(v)
    return sc.plant.check_state(x0, "x0"), ctrl.check_state(z0, "z0"), rest


def setup(source: Any, ctrl_name: str, params: Mapping[str, Any]) -> Setup:
    """Build one run's scenario, controller and initial state from its parameters (the construction path)."""
    feedback, params = split_feedback(params)
    runtime, cparams, build_kw = split(params, ctrl_name)
    sc = apply_feedback(build(source, build_kw, ctrl_name), feedback)
    ctrl = sc.controller(ctrl_name)
    changes = controller_changes(ctrl, cparams)
    if changes:
        ctrl = ctrl.replace(**changes)
    x0, z0, rest = _initial(sc, ctrl, runtime)
    if rest:
        sc = sc.replace(**rest)
    return Setup(scenario=sc, controller=ctrl, x0=x0, z0=z0, build_kw=dict(build_kw), changes=changes,
                 feedback=feedback)


def sweepable_names(sc: Scenario, ctrl_name: str, source: Any) -> list[str]:
    """The names a sweep of ``sc``'s controller ``ctrl_name`` accepts (``[i]`` ranges written ``[i] (i < n)``)."""
    ctrl = sc.controller(ctrl_name)
    out = ["x0", f"x0[i] (i < {sc.plant.n})", "z0", f"z0[i] (i < {ctrl.n_states})", "u0", "omega0"]
    for arg in ctrl._init_args:
        out.append(f"{ctrl_name}.{arg}")
        base = _vector_base(ctrl, arg)
        if base is not None and base.size:
            out.append(f"{ctrl_name}.{arg}[i] (i < {base.size})")
    for head, obj in _feedback_objects(sc).items():
        if obj is None:
            continue
        for arg in _feedback_args(obj, head):
            out.append(f"{head}.{arg}")
            base = _vector_base(obj, arg)
            if base is not None and base.size:
                out.append(f"{head}.{arg}[i] (i < {base.size})")
    source = unwrap(source)
    if isinstance(source, str):
        for k in inspect.signature(examples.EXAMPLES[source]).parameters:
            out.append(f"{k} (or plant.{k})")
    elif not isinstance(source, Scenario):
        out.append("any key your build(params) reads")
    return out


def check_names(source: Any, ctrl_name: str, first: Mapping[str, Any]) -> None:
    """Refuse, before any run, every name of ``first`` (the first run's parameters) that cannot be applied.

    Raises
    ------
    ParameterError
        One message naming every name that cannot be applied and listing those that can.
    """
    feedback, rest = split_feedback(first)
    runtime, cparams, build_kw = split(rest, ctrl_name)
    wrapped, source = source, unwrap(source)
    bad: list[str] = []
    if isinstance(source, str):
        known = set(inspect.signature(examples.EXAMPLES[source]).parameters)
        bad += [k if k in first else f"plant.{k}" for k in build_kw if k not in known]
        sc = examples.get(source, **{k: v for k, v in build_kw.items() if k in known})
    elif isinstance(source, Scenario):
        bad += [k if k in first else f"plant.{k}" for k in build_kw]
        sc = source
    else:
        tracked = _Tracking(build_kw)
        sc = source(tracked)
        if not isinstance(sc, Scenario):
            raise ParameterError(f"build(params) must return a Scenario (got {type(sc).__name__})")
        bad += [k if k in first else f"plant.{k}" for k in build_kw if k not in tracked.read]
    if isinstance(wrapped, OutputFeedback):
        sc = wrapped.apply(sc)
    for head, args in feedback.items():
        obj = _feedback_objects(sc)[head]
        for k in args:
            m = _NAME.match(k)
            if obj is None:
                bad.append(f"{head}.{k} ({sc.name} has no {head}: output feedback, Scenario.output_feedback or "
                           "--measure y --observer KIND)")
            elif m is None or m.group(1) not in _feedback_args(obj, head):
                bad.append(f"{head}.{k}")
            elif m.group(2) is not None:
                base = _vector_base(obj, m.group(1))
                if base is None or int(m.group(2)) >= base.size:
                    bad.append(f"{head}.{k}")
    ctrl = sc.controller(ctrl_name)
    others = [nm for nm in sc.controllers if nm != ctrl_name]
    for k in list(bad):
        if any(k.startswith(o + ".") for o in others):
            bad.remove(k)
            bad.append(f"{k} (a parameter of {k.split('.')[0]}, but the sweep runs {ctrl_name})")
    for k in runtime:
        m = _NAME.match(k)
        if m.group(2) is not None:
            size = sc.plant.n if m.group(1) == "x0" else ctrl.n_states
            if int(m.group(2)) >= size:
                bad.append(k)
    for k in cparams:
        m = _NAME.match(k)
        if m is None or m.group(1) not in ctrl._init_args:
            bad.append(f"{ctrl_name}.{k}")
            continue
        if m.group(2) is not None:
            base = _vector_base(ctrl, m.group(1))
            if base is None or int(m.group(2)) >= base.size:
                bad.append(f"{ctrl_name}.{k}")
    if bad:
        raise ParameterError(
            f"cannot sweep {', '.join(map(repr, bad))}: the names a sweep of {sc.name} with {ctrl_name} accepts "
            f"are {', '.join(sweepable_names(sc, ctrl_name, wrapped))}"
        )


def source_label(source: Any) -> str:
    """A short label of a sweep's scenario source."""
    if isinstance(source, OutputFeedback):
        return source_label(source.source)
    if isinstance(source, str):
        return source
    if isinstance(source, Scenario):
        return source.name
    return getattr(source, "__qualname__", type(source).__name__)


def is_builder(source: Any) -> bool:
    """True for a ``build(params)`` callable (neither an example name nor a Scenario)."""
    source = unwrap(source)
    return not isinstance(source, (str, Scenario)) and isinstance(source, Callable)


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def integer_valued(name: str, ctrl_name: str, builder: Callable[..., Any] | None,
                   scenario: Callable[[], Scenario]) -> bool:
    """True if the sweep parameter ``name`` takes integers (a seed, an order).

    A builder keyword is integer-valued when ``builder``'s parameter of that name is annotated ``int`` or has an
    integer default (example 1's ``seed: int = 0``); a controller argument when its value in ``scenario()``
    (the scenario built with its defaults, called only for a controller argument) is an integer (the ABC's
    ``n``); an initial state or an element ``[i]`` of a vector never is.
    """
    feedback, _ = split_feedback({name: 0})
    if feedback:  # an argument of the sensor (delay, seed) or the observer, by its value in the scenario
        (head, args), = feedback.items()
        m = _NAME.match(next(iter(args)))
        obj = _feedback_objects(scenario())[head]
        return m is not None and m.group(2) is None and obj is not None and _is_int(obj._init_args.get(m.group(1)))
    runtime, cparams, build_kw = split({name: 0}, ctrl_name)
    if runtime:
        return False
    if build_kw:
        key = next(iter(build_kw))
        try:
            par = inspect.signature(builder).parameters.get(key) if builder is not None else None
        except (TypeError, ValueError):  # a callable without a signature
            return False
        if par is None:
            return False
        return par.annotation in (int, "int") or _is_int(par.default)
    m = _NAME.match(next(iter(cparams)))
    if m is None or m.group(2) is not None:
        return False
    return _is_int(scenario().controller(ctrl_name)._init_args.get(m.group(1)))
