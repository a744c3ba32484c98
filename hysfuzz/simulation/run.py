"""simulate(): checks the arguments, builds (or reuses) the runner of the mode, runs it, locates failures."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from .._preflight import check_samples
from .._validate import positive, positive_integer
from ..controllers.base import Controller
from ..errors import ParameterError, SimulationError
from ..scenario import Scenario
from .continuous import INTEGRATORS, _Continuous
from .hybrid import _Hybrid
from .loop import _Loop
from .result import SimulationResult, _truncate
from .sampled import _Sampled, compiled_loop_setting

__all__ = ["simulate", "MODES", "clear_cache", "check_size", "signals", "check_horizon"]

MODES = ("continuous", "sampled")


# ------------------------------------------------------------------------------------------------------------
def _resolve(scenario: Scenario, controller: str | Controller) -> Controller:
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario (got {type(scenario).__name__})")
    if isinstance(controller, Controller):
        if controller.n != scenario.plant.n:
            raise ParameterError(
                f"controller is designed for order {controller.n} but the plant has order {scenario.plant.n}"
            )
        return controller
    if not isinstance(controller, str):
        raise ParameterError(f"controller must be a name or a Controller (got {controller!r})")
    return scenario.controller(controller)


def signals(scenario: Scenario, controller: str | Controller) -> int:
    """Columns a result stores per sample (states, hysteresis, input, controller state, outputs): for size checks."""
    ctrl = _resolve(scenario, controller)
    n_h = len(scenario.initial_hysteresis_state())
    n_est = scenario.plant.n if scenario.observer is not None else 0  # the estimate x_hat (output feedback)
    return int(scenario.plant.n + n_h + 1 + np.size(ctrl.initial_state()) + 8 + n_est)


def check_size(scenario: Scenario, controller: str | Controller, T: float, dt: float) -> int:
    """Samples of one run of ``controller`` on ``scenario``; ParameterError above the documented limits.

    See :data:`hysfuzz._preflight.MAX_SAMPLES` and :data:`hysfuzz._preflight.MAX_RESULT_BYTES`.
    """
    return check_samples(T, dt, signals(scenario, controller))
def check_horizon(T: Any, dt: Any) -> tuple[float, float, int]:
    """The horizon and time-step rules of :func:`simulate` (and of every verb that runs it).

    Parameters
    ----------
    T : float
        Horizon (s), > 0.
    dt : float
        Sample time or output step (s), ``0 < dt <= T``, with T a whole number of dt steps.

    Returns
    -------
    (T, dt, N) : (float, float, int)
        The checked values and the number of steps N = T / dt.

    Raises
    ------
    ParameterError
        A rule broken, naming it.
    """
    T = positive("T", T)
    dt = positive("dt", dt)
    if dt > T:
        raise ParameterError(f"dt must not exceed T (got dt={dt:g}, T={T:g})")
    check_samples(T, dt)  # T/dt within the sample limit (also T=1e300 with dt=1e-300), before N is formed
    N = int(round(T / dt))
    if abs(N * dt - T) > 1e-9 * T:
        raise ParameterError(f"T must be a whole number of dt steps (got T={T:g}, dt={dt:g})")
    return T, dt, N


def simulate(
    scenario: Scenario,
    controller: str | Controller = "iafc",
    *,
    mode: str = "continuous",
    T: float | None = None,
    dt: float = 1e-3,
    x0: Any = None,
    z0: Any = None,
    tau: float = 1e-3,
    tau_s: float | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_num_steps: int = 200_000,
    max_step: float | None = None,
    chunk: float = 1.0,
    integrator: str = "auto",
    substeps: int = 4,
    state_bound: float = 1e8,
    raise_on_failure: bool = True,
    sign_eps: Any = None,
) -> SimulationResult:
    """Simulate the closed loop of ``scenario`` with one of its controllers.

    Parameters
    ----------
    scenario : Scenario
        Plant, reference, initial state, horizon and controllers (e.g. ``hysfuzz.examples.example1()``).
    controller : str or Controller
        A name in ``scenario.controllers`` (``"iafc"``, ``"abc"``) or a Controller for the same plant order.
    mode : {"continuous", "sampled"}
        See :mod:`hysfuzz.simulation`.
    T : float, optional
        Horizon (s); default ``scenario.T``.
    dt : float
        Output grid step (continuous) or sample time Ts (sampled), s; ``0 < dt <= T``.
    x0, z0 : array_like, optional
        Initial plant and controller states (default the scenario's and the controller's).
    tau : float
        Continuous mode: actuator time constant (s), ``tau du/dt = u_cmd - u``.
    tau_s : float, optional
        Continuous mode: time constant (s) with which the direction detector's play operator follows the
        uncompensated command; default ``tau``. (The detector's band and boundary layer are the controller's,
        ``direction_band`` and ``direction_width``: the same in both modes and in the exported C.)
    rtol : float
        Continuous mode: CVODES relative tolerance.
    atol : float
        Continuous mode: CVODES absolute tolerance.
    max_num_steps : int
        Continuous mode: CVODES step limit per output chunk.
    max_step : float, optional
        Continuous mode: largest CVODES step (s).
    chunk : float
        Continuous mode: length (s) of each integrator call; failures are located to a chunk and what was
        computed before it is kept.
    integrator : {"auto", "cvodes"}
        Continuous mode: ``"auto"`` integrates with CVODES and, once a chunk has taken more than
        :data:`~hysfuzz.simulation.continuous.CHATTER_STEPS` steps per output step (a chattering loop), the
        remaining chunks by fixed-step RK4, each checked against half its steps
        (:mod:`hysfuzz.simulation.continuous`; ``settings["fixed_step_from"]`` of the result says from when);
        ``"cvodes"``: CVODES throughout.
    substeps : int
        Sampled mode: RK4 steps of the plant per sample.
    state_bound : float
        A state whose magnitude exceeds this is a failure (blow-up).
    raise_on_failure : bool
        When False, a failed run returns its partial result with ``status = "failed"`` instead of raising.
    sign_eps : None
        Removed: the width of the direction detector's sign is the controller's ``direction_width`` now (the
        same in both modes and in the exported C); any value is refused with a ParameterError saying so.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        Bad arguments, before any integration.
    SimulationError
        The run failed; ``err.time``, ``err.state``, ``err.hint`` say when, where and why, and
        ``err.partial`` holds the result up to the failure.
    """
    if sign_eps is not None:
        raise ParameterError(
            f"sign_eps was removed (got sign_eps={sign_eps!r}): the width of the direction detector's sign is the "
            "controller's, e.g. scenario.controller('iafc').replace(direction_width=...), the same in both modes "
            "and in the exported C"
        )
    ctrl = _resolve(scenario, controller)
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES} (got {mode!r})")
    T, dt, N = check_horizon(scenario.T if T is None else T, dt)
    x0 = scenario.plant.check_state(scenario.x0 if x0 is None else x0, "x0")
    z0 = ctrl.check_state(ctrl.initial_state() if z0 is None else z0, "z0")
    state_bound = positive("state_bound", state_bound)
    # every argument is checked in both modes (one mode's options are ignored by the other, but never a bad value)
    tau = positive("tau", tau)
    tau_s = tau if tau_s is None else positive("tau_s", tau_s)
    positive("rtol", rtol)
    positive("atol", atol)
    chunk = positive("chunk", chunk)
    max_num_steps = positive_integer("max_num_steps", max_num_steps)
    if max_step is not None:
        positive("max_step", max_step)
    if not isinstance(integrator, str) or integrator not in INTEGRATORS:
        raise ParameterError(f"integrator must be one of {INTEGRATORS} (got {integrator!r})")
    substeps = positive_integer("substeps", substeps)
    if mode == "continuous":
        settings = dict(dt=dt, tau=tau, tau_s=tau_s, rtol=rtol, atol=atol,
                        max_num_steps=max_num_steps, max_step=max_step, chunk=chunk, integrator=integrator)
        # output feedback: the controller acts at the sample instants dt on measurements (hysfuzz.simulation.hybrid)
        cls: type[_Loop] = _Continuous if scenario.observer is None else _Hybrid
    else:
        settings = dict(dt=dt, substeps=substeps)
        cls = _Sampled
    check_samples(T, dt, signals(scenario, ctrl))  # before any allocation: T=1e300 or dt=1e-300 is refused here
    runner = _runner(cls, scenario, ctrl, settings)
    settings = dict(settings)
    settings["T"] = T
    if scenario.limits is not None:
        # no limit is None (not inf): the result's metadata is strict JSON, and survives save/load unchanged
        settings["limits"] = {k: (None if isinstance(v, float) and math.isinf(v) else v)
                              for k, v in zip(("u_max", "du_max", "adaptation"), scenario.limits.key(), strict=True)}
    if scenario.observer is not None:
        settings["sensor"] = scenario.sensor.parameters()
        settings["observer"] = scenario.observer.parameters()
    t_grid = dt * np.arange(N + 1)  # after every check: nothing is allocated for a bad call
    t0 = time.perf_counter()
    X0 = np.concatenate([x0, scenario.initial_hysteresis_state(), [scenario.u0], z0, runner.initial_aux(scenario.u0),
                         runner.initial_feedback(x0)])
    X, failure, Y, max_abs, *info = runner.run(X0, t_grid)
    if info:  # the continuous mode: from when its chattering chunks ran fixed-step (hysfuzz.simulation.continuous)
        settings.update(info[0])
    wall = time.perf_counter() - t0
    res = runner.result(X, t_grid[: X.shape[0]], settings, wall, Y)
    # controller-specific failures (e.g. g-hat reaching zero) and blow-ups, located to the first bad sample
    if max_abs is not None and max_abs <= state_bound:  # the compiled loop saw every state finite and bounded
        bad = np.zeros(X.shape[0], dtype=bool)
    else:
        bad = ~np.all(np.isfinite(X), axis=1) | (np.max(np.abs(X), axis=1) > state_bound)
    hint_blowup = "the closed loop diverged: check the gains, the initial state, or enable projection"
    mask_hint = ctrl.failure(res.diagnostics)
    i_bad = int(np.argmax(bad)) if np.any(bad) else X.shape[0]
    i_ctrl = int(np.argmax(mask_hint[0])) if mask_hint is not None and np.any(mask_hint[0]) else X.shape[0]
    if failure is not None and i_ctrl < failure[0]:
        # the controller failed first (e.g. g-hat reached zero) and the integrator broke down because of it
        failure = (i_ctrl, "the controller failed (and then the integrator)", f"{mask_hint[1]}; then: {failure[2]}")
    elif failure is not None and i_bad < failure[0]:
        failure = (i_bad, "a state became non-finite or exceeded state_bound", hint_blowup)
    elif failure is None and min(i_bad, i_ctrl) < X.shape[0]:
        if i_ctrl < i_bad:
            failure = (i_ctrl, "the controller failed", mask_hint[1])
        else:
            failure = (i_bad, "a state became non-finite or exceeded state_bound", hint_blowup)
    u_bad = ~np.isfinite(res.u_cmd)
    if u_bad.any():
        # the command failed at sample k from a finite state: every limit keeps a NaN, so the state after it is
        # non-finite (found above at k + 1, reported here as what it is); at the last sample no state holds it
        k = int(np.argmax(u_bad))
        if np.all(np.isfinite(X[k])) and (failure is None or k < failure[0]):
            failure = (k, "the controller's command u became non-finite",
                       f"u = {float(res.u_cmd[k])} at t = {float(t_grid[k]):g} s from finite states: the law "
                       "divides by zero or takes a square root or logarithm of a negative number there")
    if failure is None:
        return res
    i, what, hint = failure
    i = max(i, 1)
    partial = _truncate(res, i)
    partial.status = "failed"
    names = list(scenario.plant.state_names) + [f"h_{nm}" for nm in scenario.plant.hysteresis.state_names]
    state = {nm: X[i - 1, j] for j, nm in enumerate(names)}
    state["u"] = X[i - 1, len(names)]
    for nm, blk in ctrl.split(X[i - 1, len(names) + 1 :]).items():
        state[nm] = blk
    for nm, v in res.diagnostics.items():
        state[nm] = v[min(i, v.size - 1)]
    err = SimulationError(f"{mode} simulation of {scenario.name} with {ctrl.name}: {what}",
                          time=float(t_grid[min(i, N)]), state=state, hint=hint, partial=partial)
    partial.message = str(err)
    if raise_on_failure:
        raise err
    return partial

_RUNNER_CACHE: dict[tuple, _Loop] = {}
_RUNNER_CACHE_SIZE = 32


def clear_cache() -> None:
    """Forget the closed-loop Functions and integrators built by :func:`simulate` (compiled files stay on disk)."""
    _RUNNER_CACHE.clear()


def _runner(cls: type[_Loop], scenario: Scenario, ctrl: Controller, settings: dict[str, Any]) -> _Loop:
    """The runner of (scenario's plant and reference, controller, settings), built once and reused.

    The key is the *value* of the plant, reference and controller (their ``key``, a hash of the constructor
    arguments; the objects are frozen, so a key cannot go stale) and the settings that shape the Functions. Two
    objects built alike share a runner; any changed parameter gives another. An object without a value key (a
    private symbolic copy) is not cached.
    """
    try:
        keys = (scenario.plant.key, scenario.reference.key, ctrl.key)
        if scenario.observer is not None:  # output feedback shapes the loop too
            keys += (scenario.sensor.key, scenario.observer.key)
    except (AttributeError, ParameterError):
        return cls(scenario, ctrl, settings)
    lim = scenario.limits  # the actuator limits shape the loop's Functions too
    key = (cls.__name__, *keys, tuple(sorted((k, repr(v)) for k, v in settings.items())), compiled_loop_setting(),
           None if lim is None else lim.key())
    hit = _RUNNER_CACHE.get(key)
    if hit is not None:
        return hit
    runner = cls(scenario, ctrl, settings)
    if len(_RUNNER_CACHE) >= _RUNNER_CACHE_SIZE:
        _RUNNER_CACHE.pop(next(iter(_RUNNER_CACHE)))
    _RUNNER_CACHE[key] = runner
    return runner
