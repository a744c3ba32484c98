"""A closed-loop scenario: plant, reference, initial state, horizon and the controllers designed for it."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._cache import BoundedCache
from ._frozen import Frozen, FrozenDict, freeze_mapping, value_key
from ._validate import finite_scalar, horizon, label
from .controllers.base import Controller
from .controllers.limits import ActuatorLimits
from .errors import ParameterError
from .estimation import Estimator, Sensor
from .plant import Plant
from .reference import Reference

__all__ = ["Scenario", "Deferred"]


class Deferred:
    """A controller of a :class:`Scenario` built on first use: ``Deferred(factory, *args, **kwargs)``.

    ``factory(*args, **kwargs)`` must return a :class:`~hysfuzz.Controller`. It is called the first time the
    scenario's ``controllers[name]`` (or :meth:`Scenario.controller`) is read, once (the result is kept, also
    by the copies :meth:`Scenario.replace` makes), and the controller is then checked like one given directly
    (a Controller, of the plant's order, Assumption 1 over its fuzzy bases' span) before it is returned. The
    examples' baseline controllers are deferred so that a sweep or a run of one controller does not build the
    others.
    """

    __slots__ = ("_factory", "_args", "_kwargs", "_built", "_lock")

    def __init__(self, factory: Callable[..., Controller], *args: Any, **kwargs: Any) -> None:
        if not callable(factory):
            raise ParameterError(f"Deferred needs a callable factory (got {factory!r})")
        self._factory, self._args, self._kwargs = factory, args, kwargs
        self._built: Controller | None = None
        self._lock = threading.Lock()

    @property
    def built(self) -> bool:
        """True once the factory has been called (and returned)."""
        return self._built is not None

    def get(self) -> Any:
        """The factory's result (built on the first call, under a lock; unchecked: the scenario checks it)."""
        if self._built is None:
            with self._lock:
                if self._built is None:
                    self._built = self._factory(*self._args, **self._kwargs)
        return self._built

    def __repr__(self) -> str:
        if self._built is not None:
            return repr(self._built)
        return f"<deferred {getattr(self._factory, '__qualname__', self._factory)!s}>"

    def __getstate__(self) -> tuple:
        return (self._factory, self._args, self._kwargs, self._built)

    def __setstate__(self, state: tuple) -> None:
        self._factory, self._args, self._kwargs, self._built = state
        self._lock = threading.Lock()

    def __deepcopy__(self, memo: dict) -> Deferred:
        import copy

        new = Deferred(self._factory, *copy.deepcopy(self._args, memo), **copy.deepcopy(self._kwargs, memo))
        new._built = copy.deepcopy(self._built, memo)
        return new


class _Controllers(Mapping):
    """The read-only ``controllers`` mapping of a Scenario: entries are Controllers or :class:`Deferred` ones.

    Reading a deferred entry builds it and has the owning scenario check it (:meth:`Scenario._check_controller`)
    before it is returned; a check that fails raises each time the entry is read.
    """

    def __init__(self, entries: Mapping[str, Any], owner: Scenario) -> None:
        self._entries = dict(entries)
        self._owner = owner
        self._checked: set[str] = {nm for nm, e in self._entries.items() if not isinstance(e, Deferred)}

    def __getitem__(self, name: str) -> Controller:
        e = self._entries[name]
        if not isinstance(e, Deferred):
            return e
        c = e.get()
        if name not in self._checked:
            self._owner._check_controller(name, c, deferred=True)
            self._checked.add(name)
        return c

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def checked(self) -> dict[str, Controller]:
        """The entries built and checked so far (the eager ones and the deferred ones read already)."""
        return {nm: (e.get() if isinstance(e, Deferred) else e) for nm, e in self._entries.items()
                if nm in self._checked}

    _refuse = FrozenDict._refuse  # the same refusal as the frozen dict it stands in for
    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]
    __ior__ = _refuse  # type: ignore[assignment]

    def __repr__(self) -> str:
        return "{" + ", ".join(f"{nm!r}: {e!r}" for nm, e in self._entries.items()) + "}"

    def __hash__(self) -> int:  # by value, as the frozen dict it replaces (reads every entry)
        return hash(value_key({nm: self[nm] for nm in self._entries}))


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
    controllers : dict of str to Controller or Deferred
        Controllers designed for this plant, by name (``"iafc"``, ``"abc"``); held as a read-only mapping.
        An entry may be a :class:`Deferred` controller, built and checked when it is first read.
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
    sensor : Sensor, optional
        Output feedback (``docs/output-feedback.md``): what is measured at the sample instants (noise,
        quantization, delay). None (default): the controllers read the whole state, as before.
    observer : Estimator, optional
        The state estimator whose estimate the controllers consume instead of x; needs a ``sensor`` and the
        plant's order. :meth:`output_feedback` builds both from names.

    Notes
    -----
    A :class:`Deferred` controller is built the first time it is read and checked then, before it is returned
    (its fuzzy bases widen the region of Assumption 1, which is checked again with them); the value key and
    ``==`` read, so build, every controller. A scenario is frozen (:class:`hysfuzz._frozen.Frozen`): assigning
    a field, an entry of ``controllers`` or an element of ``x0`` raises; :meth:`replace` builds a changed copy,
    validated again. Assumption 1 of the paper (g of one sign; hysfuzz's controllers need g > 0) is checked when
    the scenario is built, on a grid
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
    sensor: Sensor | None = None
    observer: Estimator | None = None

    def __post_init__(self) -> None:
        label("name", self.name)
        label("description", self.description)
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
        # a copy (replace) shares the deferred entries, so each is built once; this scenario checks them again
        given = self.controllers._entries if isinstance(self.controllers, _Controllers) else self.controllers
        self.controllers = _Controllers(given, self)
        self.paper = freeze_mapping(self.paper)
        self._check_feedback()
        self.validate()

    def _check_feedback(self) -> None:
        """The sensor and the observer: of their types, an observer only with a sensor and of the plant's order."""
        if self.sensor is not None and not isinstance(self.sensor, Sensor):
            raise ParameterError(f"sensor must be a hysfuzz.estimation.Sensor or None (got "
                                 f"{type(self.sensor).__name__})")
        if self.observer is None:
            if self.sensor is not None:
                raise ParameterError("sensor needs an observer: the controllers use the whole state, so a measured "
                                     "y must be turned into an estimate (observer='high-gain', 'levant' or "
                                     "'luenberger')")
            return
        if not isinstance(self.observer, Estimator):
            raise ParameterError(f"observer must be a hysfuzz.estimation.Estimator or None (got "
                                 f"{type(self.observer).__name__})")
        if self.sensor is None:
            raise ParameterError("observer needs a sensor (what it is fed): give sensor=Sensor(...) too")
        if self.observer.n != self.plant.n:
            raise ParameterError(f"observer is of order {self.observer.n} but the plant has order {self.plant.n}")

    def validate(self) -> None:
        """Check every field (raises ParameterError naming the field); the constructor calls it."""
        ref, n = self.reference, self.plant.n
        done = ref.__dict__.get("_hysfuzz_orders_given", ())  # kept on the frozen reference, like its caches
        if n not in done:
            ref.expressions(n)  # raises when it gives fewer than n derivatives
            ref.__dict__["_hysfuzz_orders_given"] = (*done, n)
        ctrls = self.controllers
        for nm, e in ctrls._entries.items():
            if isinstance(e, Deferred):
                if not e.built:
                    continue  # checked when first read (_Controllers.__getitem__)
                ctrls._checked.add(nm)
                e = e.get()
            self._check_controller(nm, e)
        if self.check_gain_sign:
            check_assumption1(self)

    def _check_controller(self, nm: str, c: Any, deferred: bool = False) -> None:
        """The checks of one controller entry; for a deferred one read now, also Assumption 1 with its span."""
        if not isinstance(c, Controller):
            raise ParameterError(f"controllers[{nm!r}] must be a Controller (got {type(c).__name__})")
        if c.n != self.plant.n:
            raise ParameterError(
                f"controllers[{nm!r}] is designed for order {c.n} but the plant has order {self.plant.n}"
            )
        if deferred and self.check_gain_sign:
            check_assumption1(self, extra=(c,))

    def _key_fields(self) -> dict[str, Any]:
        # no sensor and no observer: the key of a scenario without them (as before they existed)
        return {nm: getattr(self, nm) for nm in self.__dataclass_fields__
                if not (nm in ("sensor", "observer") and getattr(self, nm) is None)}

    def output_feedback(self, measure: str = "y", *, noise: float = 0.0, quantum: float = 0.0, delay: int = 0,
                        observer: str = "high-gain", observer_eps: float | None = None,
                        levant_L: float | None = None, observer_bounds: Any = None, seed: int = 0,
                        kalman_q: float | None = None, sample_time: float = 1e-3) -> Scenario:
        r"""A copy whose controllers consume an estimate from the measured output (``docs/output-feedback.md``).

        The keywords are those of ``hysfuzz run --measure y --noise STD --quantum Q --delay N --observer KIND
        --observer-eps EPS --levant-L L``. Levant's default :math:`L` is 10 :math:`\max_{[0, T]} |y_m^{(n)}|`
        (the closed loop's :math:`y^{(n)}` exceeds the reference's many times in the first transient).

        Parameters
        ----------
        measure : {"y"}
            What is measured.
        noise, quantum : float
            The sensor's noise standard deviation and quantization step (units of y), >= 0.
        delay : int
            The sensor's delay (samples), >= 0.
        observer : {"high-gain", "levant", "luenberger", "kalman"}
            The estimator (:data:`hysfuzz.estimation.OBSERVERS`).
        observer_eps : float, optional
            eps (s) of the high-gain and Luenberger observers (poles at -1/eps); default 0.003.
        levant_L : float, optional
            Levant's bound of :math:`|y^{(n)}|`.
        observer_bounds : float or sequence, optional
            Saturation of the estimate handed to the controller (Khalil's remedy against peaking); None (default)
            for none: the bounds must cover every state the loop visits, which the reference alone does not tell
            (example 2's x2 reaches 3.4 max |y_m'| in its first second).
        seed : int
            Seed of the noise sequence.
        kalman_q : float, optional
            The Kalman observer's process noise on the last state (its tuning knob,
            :class:`~hysfuzz.estimation.KalmanObserver`); its measurement variance is the sensor's,
            ``noise**2 + quantum**2 / 12``.
        sample_time : float
            The sample time (s) the Kalman gain is designed for: the ``dt`` of the runs (default 1e-3, simulate's).
        """
        from .estimation import make_observer

        sensor = Sensor(measure, noise_std=noise, quantum=quantum, delay=delay, seed=seed)
        n = self.plant.n
        if observer == "levant" and levant_L is None:
            r = np.atleast_2d(self.reference(np.linspace(0.0, self.T, 2001), n))
            levant_L = 10.0 * float(np.max(np.abs(r[n]))) or 1.0
        kalman = {"R": sensor.noise_std**2 + sensor.quantum**2 / 12.0, "q": kalman_q,
                  "sample_time": sample_time} if observer == "kalman" else {"q": kalman_q}
        est = make_observer(observer, n, eps=observer_eps, L=levant_L, bounds=observer_bounds, **kalman)
        return self.replace(sensor=sensor, observer=est)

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


#: results of the grid check by the value of what it depends on (:func:`_assumption1_key`); bounded
_ASSUMPTION1_CACHE = BoundedCache(256)


def check_assumption1(scenario: Scenario, extra: tuple[Controller, ...] = ()) -> None:
    """Assumption 1 of the paper: the plant's gain g(x, t) is of one sign, here > 0, where the loop runs.

    g is evaluated on a grid: each state from the smallest to the largest fuzzy-basis centre of the scenario's
    IAFC controllers (those built so far, a :class:`Deferred` one when it is read, and ``extra``; and x0,
    which the grid always includes) with :data:`ASSUMPTION1_POINTS` points per input (fewer for n > 3, at most
    about 20 000 points), and t at 11 points of [0, T] (only t = 0 when g does not depend on t). A plant whose
    g has free CasADi symbols (a parametric build) is not checked.

    The outcome is kept by the value of everything the grid and g are computed from (the serialisation of the
    CasADi expression g, the plant's name and order, the grid's bounds, x0, T and the number of points), so an
    equal check of another run, e.g. of a sweep where only F or the initial adaptive parameters change, is not
    evaluated again; a different g or grid is a different entry, and a failed check raises again.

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
    ctrls = scenario.controllers
    held = ctrls.checked().values() if isinstance(ctrls, _Controllers) else ctrls.values()
    for c in (*held, *extra):
        inner = getattr(c, "inner", c)
        for b in (getattr(inner, "basis_f", None), getattr(inner, "basis_g", None)):
            if b is not None and b.n_inputs == n:
                lo = np.minimum(lo, [float(ci[0]) for ci in b.centres])
                hi = np.maximum(hi, [float(ci[-1]) for ci in b.centres])
    m = max(2, min(ASSUMPTION1_POINTS, int(20000 ** (1.0 / n))))
    T = float(scenario.T)
    key = _assumption1_key(plant, x0, lo, hi, m, T)  # T: the message names it even when g does not depend on t
    hit, msg = _ASSUMPTION1_CACHE.lookup(key)
    if not hit:
        msg = _assumption1_grid(plant, x0, lo, hi, m, T, plant.gain_depends_on_time)
        _ASSUMPTION1_CACHE.store(key, msg)
    if msg is not None:
        raise ParameterError(msg)


def _assumption1_key(plant: Plant, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, m: int,
                     T: float) -> str:
    """SHA-256 of every input of :func:`_assumption1_grid`.

    g by the serialisation of its CasADi expression in the plant's symbols x (n x 1) and t, which fixes the
    Function ``(x, t) -> g`` the grid evaluates (a g holding other symbols is not checked at all); the same
    encoding as the plant's value key (:func:`hysfuzz._frozen.value_key`).
    """
    h = hashlib.sha256(plant._g.serialize().encode())  # an SX already (Plant._expr): no copy
    h.update(repr((plant.name, plant.n, m, T)).encode())
    for a in (x0, lo, hi):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


def _assumption1_grid(plant: Plant, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, m: int, T: float,
                      timed: bool) -> str | None:
    """Evaluate g on the grid of :func:`check_assumption1`: None when g > 0 everywhere on it, else the message."""
    n = plant.n
    axes = [np.unique(np.append(np.linspace(lo[i], hi[i], m), x0[i])) for i in range(n)]
    X = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    ts = np.linspace(0.0, T, 11) if timed else np.zeros(1)
    N = X.shape[1]
    XX = np.tile(X, (1, ts.size))
    TT = np.repeat(ts, N).reshape(1, -1)
    with np.errstate(all="ignore"):
        G = np.asarray(plant.g_function.map(XX.shape[1])(XX, TT), dtype=float).ravel()
    bad = ~(np.isfinite(G) & (G > 0))
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    where = f"x = {XX[:, i].tolist()}, t = {float(TT[0, i]):g}"
    gi = float(G[i])
    region = f"states in {[[float(a), float(b)] for a, b in zip(lo, hi, strict=True)]}, t in [0, {T:g}]"
    if not np.isfinite(gi):
        return (f"plant {plant.name!r}: g(x, t) is not finite ({gi}) at {where} (Assumption 1 needs g "
                f"finite and of one sign on {region})")
    pos = G[np.isfinite(G) & (G > 0)]
    if pos.size:
        j = int(np.argmax(np.isfinite(G) & (G > 0)))
        return (
            f"plant {plant.name!r}: g(x, t) changes sign on the region of interest ({region}): g = {gi:.4g} at "
            f"{where} but g = {float(G[j]):.4g} at x = {XX[:, j].tolist()}, t = {float(TT[0, j]):g}; Assumption 1 "
            "needs g of one sign (hysfuzz's controllers: g > 0) there"
        )
    return (
        f"plant {plant.name!r}: g(x, t) = {gi:.4g} <= 0 at {where} (and nowhere positive on {region}); Assumption 1 "
        "needs g > 0 (write the plant with -u, i.e. negate g and the hysteresis input, if its gain is negative)"
    )
