"""Closed-loop simulation in two modes, continuous (CVODES) and sampled (zero-order hold), and its result.

Both modes are honest about du/dt, which (2), (20) and (27) need (``controllers.md`` section 2):

- ``continuous``: the hysteresis input is an actuator state, ``tau du/dt = u_cmd - u``, so du/dt is a function
  of the state. The controller's sgn(du/dt) is the continuous form of the sampled direction detector: a play
  operator p of half-width ``direction_band`` on the uncompensated command v, relaxed with time constant
  ``tau_s`` (``tau_s p' = clip(p, v - band, v + band) - p``), and ``s = tanh((v - p) / sign_eps)`` (see
  :mod:`hysfuzz.controllers.base`). Plant, hysteresis state, actuator, adaptive parameters and the filter form
  one CasADi ODE integrated by CVODES (BDF, Newton) on an output grid.
- ``sampled``: the controller runs every Ts with a zero-order hold; sgn(du/dt) is the sign of the increment
  v_k - v_{k-1} of the uncompensated command, which is also the sign of u_k - u_{k-1}; the hysteresis jumps by
  its exact update over that increment; the plant is integrated between samples by fixed-step RK4 with the
  hysteresis output held; the adaptive laws advance by explicit Euler. The whole run is one CasADi
  ``mapaccum`` of the step; this is exactly what the exported C code runs.

Speed: the closed-loop Functions and integrators are built once per (plant, reference, controller, settings) and
reused by later calls (:func:`clear_cache` forgets them). The sampled loop is compiled to C when a compiler is
found (:mod:`hysfuzz._compiled`: CasADi code generation of one sample plus a driver loop, cached on disk by a hash
of the source) and gives the VM's numbers to rounding; set ``COMPILE = False`` in this module for the CasADi
virtual machine (``importlib.import_module("hysfuzz.simulate").COMPILE = False``).
"""

from __future__ import annotations

import json
import os
import time
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from . import _compiled
from ._io import atomic_write, refuse_existing
from ._validate import finite_vector, nonnegative, positive
from .controllers.base import Controller, smooth_sign
from .errors import ParameterError, SimulationError
from .scenario import Scenario

__all__ = ["simulate", "sampled_plant_step", "SimulationResult", "MODES", "clear_cache"]

MODES = ("continuous", "sampled")
SX = ca.SX


@dataclass
class SimulationResult:
    """One closed-loop run: time series on the output grid, parameter histories and metrics.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time (s).
    x : ndarray, shape (N, n)
        Plant state.
    u : ndarray, shape (N,)
        The hysteresis input (continuous mode: the actuator state; sampled mode: the value held from t_k).
    u_cmd : ndarray, shape (N,)
        The controller's command (equal to ``u`` in sampled mode).
    s : ndarray, shape (N,)
        The controller's sgn(du/dt).
    omega : ndarray, shape (N,)
        Hysteresis output w (units of w).
    r : ndarray, shape (N, n + 1)
        Reference and its derivatives.
    z : ndarray, shape (N, n_z)
        Controller state (adaptive parameters); :attr:`params` splits it by name.
    diagnostics : dict of str to ndarray
        Controller signals (IAFC: ``f_hat``, ``g_hat``, ``ePb``, ``u_iafc``).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    s: np.ndarray
    omega: np.ndarray
    r: np.ndarray
    z: np.ndarray
    diagnostics: dict[str, np.ndarray]
    blocks: dict[str, int]
    scenario: str = ""
    controller: str = ""
    mode: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    wall_s: float = float("nan")
    status: str = "ok"
    message: str = ""

    # -- signals --------------------------------------------------------------------------------------------
    @property
    def y(self) -> np.ndarray:
        """Output y = x1."""
        return self.x[:, 0]

    @property
    def y_ref(self) -> np.ndarray:
        """Reference y_m."""
        return self.r[:, 0]

    @property
    def e(self) -> np.ndarray:
        """Tracking error e1 = y_m - y (paper's sign convention)."""
        return self.y_ref - self.y

    @property
    def error_vector(self) -> np.ndarray:
        """The error vector e = [e, e', ..., e^(n-1)] of (22), shape (N, n)."""
        n = self.x.shape[1]
        return self.r[:, :n] - self.x

    @property
    def params(self) -> dict[str, np.ndarray]:
        """Parameter histories by block name (e.g. ``theta_f``: (N, 25))."""
        out, i = {}, 0
        for nm, size in self.blocks.items():
            out[nm] = self.z[:, i : i + size]
            i += size
        return out

    def __getattr__(self, name: str) -> Any:
        # theta_f, theta_g, ... as attributes
        blocks = self.__dict__.get("blocks", {})
        if name in blocks:
            return self.params[name]
        raise AttributeError(name)

    # -- metrics --------------------------------------------------------------------------------------------
    def mse(self, after: float = 0.0, until: float | None = None) -> float:
        """Mean square tracking error (34) over the output grid points with ``after <= t <= until``."""
        mask = self.t >= after - 1e-12
        if until is not None:
            mask &= self.t <= until + 1e-12
        if not np.any(mask):
            raise ParameterError(f"no samples with {after} <= t <= {until} (the run spans 0-{self.t[-1]:g} s)")
        return float(np.mean(self.e[mask] ** 2))

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: names, MSE (whole run and after 1 s), wall time, status."""
        return {
            "example": self.scenario, "controller": self.controller, "mode": self.mode,
            "mse": self.mse(), "mse_after_1s": self.mse(after=1.0) if self.t[-1] >= 1.0 else None,
            "wall_s": self.wall_s, "status": self.status, "T": float(self.t[-1]),
        }

    # -- files ----------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the result to an ``.npz`` file atomically (temporary file, then rename).

        Loads back bit-identical with :meth:`load`. An existing file is not overwritten unless ``force``.
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        refuse_existing(path, force)
        arrays = {k: getattr(self, k) for k in ("t", "x", "u", "u_cmd", "s", "omega", "r", "z")}
        arrays.update({f"diag_{k}": v for k, v in self.diagnostics.items()})
        meta = {
            "blocks": self.blocks, "scenario": self.scenario, "controller": self.controller,
            "mode": self.mode, "settings": self.settings, "wall_s": self.wall_s, "status": self.status,
            "message": self.message, "diagnostics": list(self.diagnostics),
        }
        arrays["meta"] = np.array(json.dumps(meta, default=str))
        return atomic_write(path, lambda fh: np.savez(fh, **arrays), force=force)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Read a result written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            diag = {k: f[f"diag_{k}"] for k in meta["diagnostics"]}
            return cls(
                t=f["t"], x=f["x"], u=f["u"], u_cmd=f["u_cmd"], s=f["s"], omega=f["omega"], r=f["r"],
                z=f["z"], diagnostics=diag, blocks=meta["blocks"], scenario=meta["scenario"],
                controller=meta["controller"], mode=meta["mode"], settings=meta["settings"],
                wall_s=meta["wall_s"], status=meta["status"], message=meta["message"],
            )

    def to_csv(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write t, y, y_ref, e, u, u_cmd, omega, the states, diagnostics and parameters as CSV (atomically)."""
        path = refuse_existing(path, force)
        cols = {"t": self.t, "y": self.y, "y_ref": self.y_ref, "e": self.e, "u": self.u, "u_cmd": self.u_cmd,
                "s": self.s, "omega": self.omega}
        for i in range(self.x.shape[1]):
            cols[f"x{i + 1}"] = self.x[:, i]
        cols.update(self.diagnostics)
        for nm, arr in self.params.items():
            for j in range(arr.shape[1]):
                cols[f"{nm}_{j}"] = arr[:, j]
        data = np.column_stack(list(cols.values()))
        return atomic_write(
            path, lambda fh: np.savetxt(fh, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g"),
            binary=False, force=force,
        )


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
    sign_eps: float = 0.03,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_num_steps: int = 200_000,
    max_step: float | None = None,
    chunk: float = 1.0,
    substeps: int = 4,
    state_bound: float = 1e8,
    raise_on_failure: bool = True,
) -> SimulationResult:
    """Simulate the closed loop of ``scenario`` with one of its controllers.

    Parameters
    ----------
    scenario : Scenario
        Plant, reference, initial state, horizon and controllers (e.g. ``hysfuzz.examples.example1()``).
    controller : str or Controller
        A name in ``scenario.controllers`` (``"iafc"``, ``"abc"``) or a Controller for the same plant order.
    mode : {"continuous", "sampled"}
        See the module docstring.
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
        uncompensated command; default ``tau``.
    sign_eps : float
        Continuous mode: width (units of u) of the smooth sign ``tanh((v - p) / sign_eps)``; 0 for the exact
        sign (hard for CVODES). Keep it below the controller's ``direction_band``.
    rtol, atol : float
        Continuous mode: CVODES tolerances.
    max_num_steps : int
        Continuous mode: CVODES step limit per output chunk.
    max_step : float, optional
        Continuous mode: largest CVODES step (s).
    chunk : float
        Continuous mode: length (s) of each integrator call; failures are located to a chunk and what was
        computed before it is kept.
    substeps : int
        Sampled mode: RK4 steps of the plant per sample.
    state_bound : float
        A state whose magnitude exceeds this is a failure (blow-up).
    raise_on_failure : bool
        When False, a failed run returns its partial result with ``status = "failed"`` instead of raising.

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
    ctrl = _resolve(scenario, controller)
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES} (got {mode!r})")
    T = positive("T", scenario.T if T is None else T)
    dt = positive("dt", dt)
    if dt > T:
        raise ParameterError(f"dt must not exceed T (got dt={dt:g}, T={T:g})")
    x0 = scenario.plant.check_state(scenario.x0 if x0 is None else x0, "x0")
    z0 = ctrl.check_state(ctrl.initial_state() if z0 is None else z0, "z0")
    N = int(round(T / dt))
    if abs(N * dt - T) > 1e-9 * T:
        raise ParameterError(f"T must be a whole number of dt steps (got T={T:g}, dt={dt:g})")
    state_bound = positive("state_bound", state_bound)
    if mode == "continuous":
        tau = positive("tau", tau)
        tau_s = tau if tau_s is None else positive("tau_s", tau_s)
        sign_eps = nonnegative("sign_eps", sign_eps)
        positive("rtol", rtol)
        positive("atol", atol)
        chunk = positive("chunk", chunk)
        if not isinstance(max_num_steps, int) or max_num_steps < 1:
            raise ParameterError(f"max_num_steps must be a positive integer (got {max_num_steps!r})")
        if max_step is not None:
            positive("max_step", max_step)
        settings = dict(dt=dt, tau=tau, tau_s=tau_s, sign_eps=sign_eps, rtol=rtol, atol=atol,
                        max_num_steps=max_num_steps, max_step=max_step, chunk=chunk)
        runner = _runner(_Continuous, scenario, ctrl, settings)
    else:
        if not isinstance(substeps, int) or substeps < 1:
            raise ParameterError(f"substeps must be a positive integer (got {substeps!r})")
        settings = dict(dt=dt, substeps=substeps)
        runner = _runner(_Sampled, scenario, ctrl, settings)
    settings = dict(settings)
    settings["T"] = T
    t_grid = dt * np.arange(N + 1)  # after every check: nothing is allocated for a bad call
    t0 = time.perf_counter()
    X0 = np.concatenate([x0, scenario.initial_hysteresis_state(), [scenario.u0], z0, runner.initial_aux(scenario.u0)])
    X, failure, Y, max_abs = runner.run(X0, t_grid)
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


#: Compile the sampled loop to C (see :mod:`hysfuzz._compiled`): None = whenever a C compiler is found,
#: False = always the CasADi virtual machine, True = compile (falls back to the VM if compilation fails).
COMPILE: bool | None = None

_RUNNER_CACHE: dict[tuple, tuple[tuple[weakref.ref, ...], _Loop]] = {}
_RUNNER_CACHE_SIZE = 32


def clear_cache() -> None:
    """Forget the closed-loop Functions and integrators built by :func:`simulate` (compiled files stay on disk)."""
    _RUNNER_CACHE.clear()


def _runner(cls: type[_Loop], scenario: Scenario, ctrl: Controller, settings: dict[str, Any]) -> _Loop:
    """The runner of (scenario's plant and reference, controller, settings), built once and reused.

    The key is the identity of the plant, reference and controller objects (weakly referenced, so a dead object
    never matches a new one at the same address) and the settings that shape the Functions.
    """
    objs = (scenario.plant, scenario.reference, ctrl)
    key = (cls.__name__, *map(id, objs), tuple(sorted((k, v) for k, v in settings.items())), COMPILE)
    hit = _RUNNER_CACHE.get(key)
    if hit is not None and all(r() is o for r, o in zip(hit[0], objs, strict=True)):
        return hit[1]
    runner = cls(scenario, ctrl, settings)
    try:
        refs = tuple(weakref.ref(o) for o in objs)
    except TypeError:  # an object that cannot be weakly referenced: do not cache
        return runner
    if len(_RUNNER_CACHE) >= _RUNNER_CACHE_SIZE:
        _RUNNER_CACHE.pop(next(iter(_RUNNER_CACHE)))
    _RUNNER_CACHE[key] = (refs, runner)
    return runner


def _truncate(res: SimulationResult, i: int) -> SimulationResult:
    cut = {k: getattr(res, k)[:i] for k in ("t", "x", "u", "u_cmd", "s", "omega", "r", "z")}
    return SimulationResult(**cut, diagnostics={k: v[:i] for k, v in res.diagnostics.items()},
                            blocks=res.blocks, scenario=res.scenario, controller=res.controller, mode=res.mode,
                            settings=res.settings, wall_s=res.wall_s)


class _Loop:
    """Shared symbols and the output map of both modes."""

    def __init__(self, scenario: Scenario, ctrl: Controller, settings: dict[str, Any]) -> None:
        self.sc, self.ctrl, self.settings = scenario, ctrl, settings
        pl = scenario.plant
        self.n, self.nh, self.nz = pl.n, pl.hysteresis.n_states, ctrl.n_states
        self.nX = self.n + self.nh + 1 + self.nz + self.n_aux
        self.ref = scenario.reference.function(pl.n)
        self.X = SX.sym("X", self.nX)
        self.t = SX.sym("t")
        self.diagnostic_names = ctrl.diagnostic_names
        self._output_maps: dict[int, ca.Function] = {}

    def _output_map_n(self, n: int) -> ca.Function:
        if n not in self._output_maps:
            self._output_maps[n] = self.output_map.map(n)
        return self._output_maps[n]

    def split(self, X: SX) -> tuple[SX, SX, SX, SX, SX]:
        """x, hysteresis state, hysteresis input, controller state, auxiliary (direction) states."""
        n, nh, nz = self.n, self.nh, self.nz
        i = n + nh + 1
        return X[:n], X[n : n + nh], X[n + nh], X[i : i + nz], X[i + nz :]

    def result(self, X: np.ndarray, t: np.ndarray, settings: dict[str, Any], wall: float,
               Y: np.ndarray | None = None) -> SimulationResult:
        if Y is not None and Y.shape[0] == t.size:
            out = Y.T
        else:
            out = np.asarray(self._output_map_n(t.size)(ca.DM(np.asfortranarray(X.T)), ca.DM(t.reshape(1, -1))))
        u_cmd, s, w = out[0], out[1], out[2]
        r = out[3 : 4 + self.n].T
        diag = {nm: out[4 + self.n + j] for j, nm in enumerate(self.diagnostic_names)}
        n, nh = self.n, self.nh
        x, ua, z = X[:, :n], X[:, n + nh], X[:, n + nh + 1 : n + nh + 1 + self.nz]
        return SimulationResult(
            t=t, x=x, u=self.recorded_u(ua, u_cmd), u_cmd=u_cmd, s=s, omega=w, r=r, z=z, diagnostics=diag,
            blocks=dict(self.ctrl.blocks), scenario=self.sc.name, controller=self.ctrl.name,
            mode=self.mode, settings=settings, wall_s=wall,
        )


class _Continuous(_Loop):
    mode = "continuous"
    n_aux = 1  # p, the direction detector's play operator on the uncompensated command

    @staticmethod
    def initial_aux(u0: float) -> np.ndarray:
        return np.array([float(u0)])

    def __init__(self, scenario: Scenario, ctrl: Controller, settings: dict[str, Any]) -> None:
        super().__init__(scenario, ctrl, settings)
        pl, hy = scenario.plant, scenario.plant.hysteresis
        x, h, ua, z, vf = self.split(self.X)
        t = self.t
        r = self.ref(t)
        v = ctrl.uncompensated(x, z, r)
        band = float(ctrl.direction_band)
        # play operator of half-width `band` on v, relaxed with time constant tau_s; s is the side v is on
        pdot = (ca.fmin(ca.fmax(vf, v - band), v + band) - vf) / settings["tau_s"]
        s = smooth_sign(v - vf, settings["sign_eps"])
        u = ctrl.law(x, z, r, s)
        uadot = (u - ua) / settings["tau"]
        w = hy.output(ua, h)
        Xdot = ca.vertcat(pl.rhs(x, w, t), hy.state_rate(ua, uadot, h), uadot, ctrl.rate(x, z, r, s), pdot)
        self.rhs = ca.Function("closed_loop_rhs", [self.X, t], [Xdot], {"cse": True})
        diag = ctrl.diagnostics(x, z, r, s)
        self.output_map = ca.Function(
            "closed_loop_outputs", [self.X, t], [ca.vertcat(u, s, w, r, *diag.values())], {"cse": True}
        )
        # the integrator takes the chunk's start time as a parameter p, so one integrator serves every chunk
        p = SX.sym("t_start")
        tl = SX.sym("t_local")
        dae = {"x": self.X, "p": p, "t": tl, "ode": self.rhs(self.X, tl + p)}
        dt = settings["dt"]
        self.m = max(1, int(round(settings["chunk"] / dt)))
        opts: dict[str, Any] = {
            "abstol": settings["atol"], "reltol": settings["rtol"], "max_num_steps": settings["max_num_steps"],
        }
        if settings["max_step"] is not None:
            opts["max_step_size"] = settings["max_step"]
        self._dae, self._opts, self._dt = dae, opts, dt
        self._integrators: dict[int, ca.Function] = {}

    def _integrator(self, m: int) -> ca.Function:
        if m not in self._integrators:
            grid = self._dt * np.arange(1, m + 1)
            self._integrators[m] = ca.integrator("closed_loop", "cvodes", self._dae, 0.0, grid, self._opts)
        return self._integrators[m]

    def recorded_u(self, ua: np.ndarray, u_cmd: np.ndarray) -> np.ndarray:
        return ua

    def run(self, X0: np.ndarray, t_grid: np.ndarray):
        N = t_grid.size - 1
        out = np.empty((N + 1, self.nX))
        out[0] = X0
        # the recorded signals, evaluated chunk by chunk on the integrator's own DM output (converting the whole
        # trajectory back to a DM afterwards costs more than the integration of a short run)
        ny = self.output_map.size1_out(0)
        Y = np.empty((N + 1, ny))
        Y[0] = np.asarray(self.output_map(X0, t_grid[0])).ravel()
        k = 0
        Xk = X0
        while k < N:
            m = min(self.m, N - k)
            try:
                sol = self._integrator(m)(x0=Xk, p=t_grid[k])
            except RuntimeError:
                # keep what can be computed: redo the chunk one output step at a time up to the failure
                good, exc = self._step_until_failure(Xk, t_grid, k, m)
                if good:
                    out[k + 1 : k + 1 + len(good)] = good
                if exc is None:  # the restarted steps got through: carry on
                    k += m
                    Xk = out[k]
                    continue
                k += len(good)
                m = 1
                msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else repr(exc)
                hint = (
                    "CVODES could not advance "
                    f"between t = {t_grid[k]:g} and {t_grid[k + m]:g} s ({msg}); the loop may be diverging "
                    "(see the state), or stiff beyond the step limit: raise max_num_steps, loosen rtol/atol, "
                    "increase tau or sign_eps, or try mode='sampled'"
                )
                return out[: k + 1], (k + 1, "the integrator failed", hint), None, None
            xf = sol["xf"]
            Xs = np.asarray(xf).T
            out[k + 1 : k + m + 1] = Xs
            Y[k + 1 : k + m + 1] = np.asarray(self._output_map_n(m)(xf, ca.DM(t_grid[k + 1 : k + m + 1]).T)).T
            if not np.all(np.isfinite(Xs)):
                bad = int(np.argmax(~np.all(np.isfinite(Xs), axis=1)))
                hint = "the closed loop diverged: check the gains or enable projection"
                return out[: k + bad + 1], (k + bad + 1, "a state became non-finite", hint), None, None
            k += m
            Xk = Xs[-1]
        return out, None, Y, None

    def _step_until_failure(self, Xk: np.ndarray, t_grid: np.ndarray, k: int, m: int):
        """Integrate output steps k+1..k+m one at a time; the finite states reached and the error (or None)."""
        good: list[np.ndarray] = []
        for j in range(m):
            try:
                Xk = np.asarray(self._integrator(1)(x0=Xk, p=t_grid[k + j])["xf"]).ravel()
            except RuntimeError as exc:
                return good, exc
            if not np.all(np.isfinite(Xk)):
                return good, RuntimeError("the state became non-finite")
            good.append(Xk)
        return good, None


def sampled_plant_step(scenario: Scenario, sample_time: float, substeps: int = 4) -> ca.Function:
    """The plant-and-hysteresis part of one sample of the ``sampled`` mode, as a CasADi Function.

    ``(x, h, u_prev, u, t) -> (x_next, h_new, w)``: the hysteresis jumps by its exact update over the
    increment ``u - u_prev`` (``h_new``, output ``w`` held over the sample), then the plant is integrated over
    ``[t, t + Ts]`` by ``substeps`` fixed RK4 steps with ``w`` held. The ``sampled`` mode of :func:`simulate`
    and the code generator's closed-loop checks share this one definition.

    Parameters
    ----------
    scenario : Scenario
        Gives the plant (1) and its hysteresis.
    sample_time : float
        Ts > 0 (s).
    substeps : int
        RK4 steps per sample (>= 1).
    """
    Ts = positive("sample_time", sample_time)
    if not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ParameterError(f"substeps must be a positive integer (got {substeps!r})")
    pl, hy = scenario.plant, scenario.plant.hysteresis
    x, h = SX.sym("x", pl.n), SX.sym("h", hy.n_states)
    u_prev, u, t = SX.sym("u_prev"), SX.sym("u"), SX.sym("t")
    xk, h_new, w = _plant_sample_expressions(scenario, Ts, int(substeps), x, h, u_prev, u, t)
    return ca.Function("plant_sample", [x, h, u_prev, u, t], [xk, h_new, w],
                       ["x", "h", "u_prev", "u", "t"], ["x_next", "h_new", "w"])


def _plant_sample_expressions(scenario: Scenario, Ts: float, M: int, x: SX, h: SX, u_prev: SX, u: SX, t: SX):
    """The expressions of :func:`sampled_plant_step` (also for plants with free symbols, as in sweeps)."""
    pl, hy = scenario.plant, scenario.plant.hysteresis
    h_new = hy.exact_step(u_prev, u, h)
    w = hy.output(u, h_new)
    hstep = Ts / M
    xk = x
    for j in range(M):
        tj = t + j * hstep
        k1 = pl.rhs(xk, w, tj)
        k2 = pl.rhs(xk + hstep / 2 * k1, w, tj + hstep / 2)
        k3 = pl.rhs(xk + hstep / 2 * k2, w, tj + hstep / 2)
        k4 = pl.rhs(xk + hstep * k3, w, tj + hstep)
        xk = xk + hstep / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return xk, h_new, w


class _Sampled(_Loop):
    mode = "sampled"
    n_aux = 2  # the controller's direction memory m = [v_ext, s_prev]

    @staticmethod
    def initial_aux(u0: float) -> np.ndarray:
        return Controller.initial_memory(u0)

    def __init__(
        self, scenario: Scenario, ctrl: Controller, settings: dict[str, Any], params: SX | None = None
    ) -> None:
        super().__init__(scenario, ctrl, settings)
        Ts = settings["dt"]
        M = settings["substeps"]
        x, h, u_prev, z, mem = self.split(self.X)
        t = self.t
        r = self.ref(t)
        if params is None:
            z_next, u, mem_next = ctrl.step_function(Ts)(z, x, r, mem)
        else:
            # a parametric loop (hysfuzz.sweep) has free symbols, which a Function cannot hold: the same
            # expressions as Controller.step_function, inlined
            z_next, u, mem_next = ctrl.step_expressions(z, x, r, mem, Ts)
        s = mem_next[1]
        xk, h_new, w = _plant_sample_expressions(scenario, Ts, M, x, h, u_prev, u, t)
        X_next = ca.densify(ca.vertcat(xk, h_new, u, z_next, mem_next))
        diag = ctrl.diagnostics(x, z, r, s)
        outs = ca.densify(ca.vertcat(u, s, w, r, *diag.values()))  # dense: the compiled loop reads plain arrays
        # params: free symbols of a parametric scenario (hysfuzz.sweep), an input of every Function below
        self.params = SX(0, 1) if params is None else params
        pin = [self.params] if params is not None else []
        self.output_map = ca.Function("sampled_outputs", [self.X, t, *pin], [outs])
        self.sample = ca.Function("closed_loop_sample", [self.X, t, *pin], [X_next], ["X", "t", *(["p"] * bool(pin))],
                                  ["X_next"])
        # one sample and its recorded signals, common subexpressions merged: what the compiled loop runs
        self.io = ca.Function("hysfuzz_io", [self.X, t, self.params], [X_next, outs], ["X", "t", "p"], ["X_next", "y"],
                              {"cse": True})
        self._cache: dict[int, ca.Function] = {}
        self._loop: _compiled.CompiledLoop | None | bool = False  # False: not tried yet

    def recorded_u(self, ua: np.ndarray, u_cmd: np.ndarray) -> np.ndarray:
        return u_cmd  # the value held over [t_k, t_k + Ts)

    def compiled(self) -> _compiled.CompiledLoop | None:
        """The compiled loop (built or loaded on first use), or None for the virtual machine (see COMPILE)."""
        if COMPILE is False:
            return None
        if self._loop is False:
            self._loop = _compiled.compile_loop(self.io)
        return self._loop

    def run(self, X0: np.ndarray, t_grid: np.ndarray, p: Any = None):
        loop = self.compiled()
        if loop is not None:
            X, Y, acc = loop.run(X0, t_grid, p)
            # acc[5] = max |X| (NaN-propagating), acc[6] = first non-finite sample or -1
            return X, None, Y, (float(acc[5]) if acc[6] < 0 else None)
        N = t_grid.size - 1
        if N not in self._cache:
            self._cache[N] = self.sample.mapaccum("closed_loop_run", N)
        pin = [] if self.params.numel() == 0 else [np.zeros(0) if p is None else p]
        Xs = np.asarray(self._cache[N](X0, t_grid[:-1].reshape(1, -1), *pin)).T
        return np.vstack([X0, Xs]), None, None, None


def check_grid(name: str, t: Any) -> np.ndarray:
    """Validate an output grid: finite, starting at 0 or later, strictly increasing."""
    a = finite_vector(name, t)
    if a.size < 2:
        raise ParameterError(f"{name} must have at least two points (got {a.tolist()})")
    if np.any(np.diff(a) <= 0):
        i = int(np.argmax(np.diff(a) <= 0)) + 1
        raise ParameterError(
            f"{name} must be strictly increasing (got {name}[{i - 1}]={a[i - 1]:g}, {name}[{i}]={a[i]:g})"
        )
    return a
