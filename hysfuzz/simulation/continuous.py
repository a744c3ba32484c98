"""The ``continuous`` mode: actuator state, continuous direction detector, one CasADi ODE integrated by CVODES.

Speed (``docs/performance.md``): CVODES solves its Newton systems with a dense LU (``lapacklu``; the closed
loop has ~40 states and a third of its Jacobian is non-zero, where the default sparse QR costs twice as much),
and for runs of at least :data:`JIT_MIN_STEPS` output steps the right-hand side and its Jacobian are compiled
to C (CasADi ``jit``, plain ``-O1``, no fast-math: the VM's numbers to rounding). A compiled integrator is
serialised with its binary embedded into the disk cache of :func:`hysfuzz.simulation.compiled.cache_dir`,
named by a hash of the model, the options and the CasADi version, so another process loads it (~0.3 s)
instead of compiling it (~1.2 s). :func:`hysfuzz.simulation.use_compiled_loop` governs it as for the sampled
mode: ``False`` never compiles, ``True`` always, ``None`` (default) for runs of ``>= JIT_MIN_STEPS`` steps when a
C compiler is found.

Chattering (``integrator="auto"``, the default of :func:`hysfuzz.simulate`): a loop whose command rides a bound
bang-bang (example 2's ABC at u_s = 10: a ~500 Hz limit cycle of the actuator u_a between the clamped targets
+-u_max, through the lag tau) is a smooth fast oscillation that CVODES resolves to rtol = 1e-8 with ~200 BDF
steps per 1-ms output step (25 s of CPU for 20 s, ``benchmarks/chattering.py``). The time goes into those
steps, not into the corners of the clamp (measured on 1 s of it while choosing, #27): smoothing the clamp, the
``|du/dt|`` of (2) or removing the detector's play state changes the step count by < 6 %, BDF order 2 needs 8
times more steps, Adams with functional iteration halves the time, rtol = 1e-4 takes 4.6 times fewer steps (still
~5 s) with the 20-s MSE off in its 4th digit. So once a chunk has taken more than :data:`CHATTER_STEPS`
CVODES steps per output step, the remaining chunks are integrated by the classical fourth-order Runge-Kutta
method with the fixed step :data:`RK_STEP` (explicit: no Newton systems; compiled to C by
:func:`hysfuzz.simulation.compiled.compile_loop`), each chunk checked against the same chunk at half the steps:
it is kept when the output y = x_1 of the two agrees within :data:`RK_CHECK` (the RK4 error of y is ~1/15 of
that difference, below 1e-5 absolute) and every state is finite, else that chunk and the rest run with CVODES
(an unstable or inaccurate fixed step is never kept). A run with ``rtol`` below :data:`AUTO_MIN_RTOL` (tighter
than the default) keeps CVODES: it asks for more than that check holds. The chattering states (u_a, omega,
du/dt) are then not the CVODES trajectory point by point (the phase of a 500 Hz cycle drifts between any two
step sizes over seconds) but the same cycle: examples 2 and 3's ABC over 20 s give the MSE (34) of CVODES within
2e-9 relative and the same reversals of u, in 1/15 of the CPU time (``benchmarks/chattering.py``;
``tests/test_continuous_speed.py`` checks example 2 on 2 s); example 2's MSE over 1-20 s (5.6e-10, the chattering
ripple of y alone) moves by 2e-5 relative. The effort measures of such a run on the output grid depend on the
trajectory: example 3's total variation of u is 8.39e4 by CVODES (rtol 1e-8 and 1e-7), 8.60e4-8.66e4 by RK4
(10-40 us), mean u^2 21.75 against 21.93-22.05 (docs/guide/simulation.md). ``integrator="cvodes"`` keeps
CVODES throughout; the result's
``settings["fixed_step_from"]`` is the time from which RK4 ran (None: CVODES only).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import tempfile
import threading
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..controllers.base import Controller, saturated_sign
from ..scenario import Scenario
from . import compiled as _compiled
from . import sampled as _sampled
from .loop import SX, _Loop

#: CVODES's linear solver for its Newton systems (CasADi plugin name); ``"qr"`` was the earlier default.
LINEAR_SOLVER = "lapacklu"
#: compile the right-hand side and Jacobian (setting None) only for runs of at least this many output steps:
#: the compilation (~1.2 s, once per model on a machine) pays off from a few seconds of simulated time.
JIT_MIN_STEPS = 5000
JIT_FLAGS = ("-O1",)
_JIT_VERSION = "1"
#: integrators of the continuous mode: ``"auto"`` (CVODES, fixed-step RK4 once chattering; module docstring) and
#: ``"cvodes"`` (CVODES throughout)
INTEGRATORS = ("auto", "cvodes")
#: a chunk in which CVODES took more than this many steps per output step is chattering (a run of example 1's
#: IAFC takes < 1 step per 1-ms output step, example 2's ABC at u_s = 10 about 200)
CHATTER_STEPS = 50
#: the fixed RK4 step (s) after the switch (at most; an even number of steps per output step): 20 us resolves
#: example 2's ABC limit cycle (~3000 rad/s: h omega = 0.06) and is stable for its stiffest rate (alpha |du/dt|
#: of (2), up to 2 u_max / tau = 2e4 1/s: h lambda = 0.4 < 2.78)
RK_STEP = 2e-5
#: the switch is made only at this rtol or a looser one (the default of :func:`hysfuzz.simulate`): a run asking
#: for tighter tolerances asks for more than the fixed-step check (:data:`RK_CHECK`) holds, and keeps CVODES
AUTO_MIN_RTOL = 1e-8
#: a fixed-step chunk is kept when max |y_h - y_2h| <= RK_CHECK * max(1, max |y|) over it (y = x_1)
RK_CHECK = 1e-4
_jit_lock = threading.Lock()


def _options_key(opts: dict[str, Any]) -> str:
    """The options as a cache key: everything but the folder of the jit temporaries."""
    jo = {k: v for k, v in opts.get("jit_options", {}).items() if k != "directory"}
    return repr(sorted((k, repr(jo if k == "jit_options" else v)) for k, v in opts.items()))


def _jit_dir() -> str:
    """The folder for CasADi's jit temporaries: ``jit/`` in the compiled-code cache (CasADi removes its own files
    when it is done with them; unique suffixes keep processes apart), never the user's working directory."""
    d = _compiled.cache_dir() / "jit"
    d.mkdir(parents=True, exist_ok=True)
    return str(d)


class _Continuous(_Loop):
    mode = "continuous"
    n_aux = 1  # p, the direction detector's play operator on the uncompensated command

    @staticmethod
    def initial_aux(u0: float) -> np.ndarray:
        return np.array([float(u0)])

    def __init__(self, scenario: Scenario, ctrl: Controller, settings: dict[str, Any]) -> None:
        super().__init__(scenario, ctrl, settings)
        t = self.t
        r = self.ref(t)
        Xdot, (u, s, w, diag) = self.closed_loop(self.X, t, r)
        self.rhs = ca.Function("closed_loop_rhs", [self.X, t], [Xdot], {"cse": True})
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
            "linear_solver": LINEAR_SOLVER,
            # a NaN in the right-hand side or its Jacobian is a failed evaluation CVODES recovers from or reports
            # (the SimulationError names its flag); CasADi's warning per evaluation would print it hundreds of times
            "show_eval_warnings": False,
            # CVODES's own error handler printed its messages on the C-level stderr ("t + h = t on the next
            # step" per step of a stall, "mxstep steps taken before reaching tout"): the SimulationError says
            # when (the output step), in which state and with which flag (CV_TOO_MUCH_WORK, ...), once (#23)
            "disable_internal_warnings": True,
        }
        if settings["max_step"] is not None:
            opts["max_step_size"] = settings["max_step"]
        self._dae, self._opts, self._dt = dae, opts, dt
        self.integrator = settings.get("integrator", "cvodes")
        self._may_switch = self.integrator == "auto" and settings["rtol"] >= AUTO_MIN_RTOL
        self._rk: dict[int, Any] = {}
        self._integrators: dict[tuple[int, bool], ca.Function] = {}
        self._bufs: dict[tuple[int, bool], tuple] = {}
        self._gbufs: dict[tuple[int, bool], tuple] = {}
        # the buffers are shared by every call of this (cached) runner: one run at a time (CasADi held the GIL
        # through each integrator call before, so threads never ran continuous runs side by side anyway)
        self._run_lock = threading.Lock()

    def closed_loop(self, X: SX, t: SX, r: SX) -> tuple[SX, tuple[SX, SX, SX, dict[str, SX]]]:
        """The closed-loop ODE of this mode for the state ``X``, time ``t`` and reference vector ``r``.

        Returns ``Xdot`` and ``(u_cmd, s, w, diagnostics)``. :meth:`__init__` calls it with ``r = y_m(t)``;
        :func:`hysfuzz.interop.closed_loop_nlsys` with ``r`` a symbol (the reference as an input).
        """
        ctrl, settings = self.ctrl, self.settings
        pl, hy = self.sc.plant, self.sc.plant.hysteresis
        x, h, ua, z, vf = self.split(X)
        v = ctrl.direction_signal(x, z, r)
        band = float(ctrl.direction_band)
        # play operator of half-width `band` on v, relaxed with time constant tau_s; s is the side v is on,
        # through the controller's boundary layer (hysfuzz.controllers.base)
        pdot = (ca.fmin(ca.fmax(vf, v - band), v + band) - vf) / settings["tau_s"]
        s = saturated_sign(v - vf, float(ctrl.direction_width))
        u = ctrl.law(x, z, r, s)
        lim = self.sc.limits
        if lim is None:
            uadot = (u - ua) / settings["tau"]
            zdot = ctrl.rate(x, z, r, s)
        else:
            # exact clamp of the actuator's target and of its rate (hysfuzz.controllers.limits)
            target, clamped = lim.clamp_target(u)
            uadot = lim.clamp_rate((target - ua) / settings["tau"])
            zdot = ctrl.limited_rate(x, z, r, s, target, clamped, lim)
        w = hy.output(ua, h)
        Xdot = ca.vertcat(pl.rhs(x, w, t), hy.state_rate(ua, uadot, h), uadot, zdot, pdot)
        return Xdot, (u, s, w, ctrl.diagnostics(x, z, r, s))

    def _integrator(self, m: int, jit: bool = False) -> ca.Function:
        """The integrator over m output steps; ``jit``: the compiled one (built, or loaded from the disk cache)."""
        key = (m, bool(jit))
        if key not in self._integrators:
            grid = self._dt * np.arange(1, m + 1)
            F = self._compiled_integrator(grid) if jit else None
            if F is None:
                F = ca.integrator("closed_loop", "cvodes", self._dae, 0.0, grid, self._opts)
            self._integrators[key] = F
        return self._integrators[key]

    def _jit_options(self) -> dict[str, Any] | None:
        cc = _compiled.compiler()
        if cc is None:
            return None
        # CasADi writes its temporary C and object files into jit_options["directory"] (default: the working
        # directory): the cache's jit/ folder keeps the user's folder clean
        return {"jit": True, "compiler": "shell", "jit_serialize": "embed", "jit_name": "hysfuzz_jit",
                "jit_temp_suffix": True,
                "jit_options": {"flags": list(JIT_FLAGS), "compiler": cc, "verbose": False,
                                "directory": _jit_dir() + os.sep}}

    def _compiled_integrator(self, grid: np.ndarray) -> ca.Function | None:
        """CVODES with the rhs and Jacobian compiled by CasADi's jit, cached on disk; None without a compiler."""
        jo = self._jit_options()
        if jo is None:
            return None
        opts = dict(self._opts, **jo)
        model = ca.Function("closed_loop_dae", [self._dae["x"], self._dae["p"], self._dae["t"]], [self._dae["ode"]])
        return _load_or_build("cvodes", [model.serialize(), _options_key(opts),
                                         repr(grid.tolist())],
                              lambda: ca.integrator("closed_loop", "cvodes", self._dae, 0.0, grid, opts))

    def _compiled_output_map(self, m: int) -> ca.Function | None:
        """The output map on m points, compiled by CasADi's jit and cached on disk; None without a compiler."""
        jo = self._jit_options()
        if jo is None:
            return None
        X, t = self.X, self.t
        base = self.output_map

        def build() -> ca.Function:
            return ca.Function("closed_loop_outputs", [X, t], [base(X, t)], {"cse": True, **jo}).map(m)

        return _load_or_build("outputs", [base.serialize(), _options_key(jo), str(m)],
                              build)

    def rk_steps(self) -> int:
        """Fixed RK4 steps per output step after a switch: the even number making each step at most RK_STEP."""
        return 2 * max(1, math.ceil(self._dt / (2 * RK_STEP) - 1e-9))

    def _rk_loop(self, M: int):
        """The compiled loop of M classical RK4 steps per output step (and the recorded signals); None when
        compiled loops are off or there is no C compiler."""
        if M not in self._rk:
            self._rk[M] = None
            if _sampled.compiled_loop_setting() is not False:
                h = self._dt / M
                Xs, ts = SX.sym("X", self.nX), SX.sym("t")
                k1 = self.rhs(Xs, ts)
                k2 = self.rhs(Xs + h / 2 * k1, ts + h / 2)
                k3 = self.rhs(Xs + h / 2 * k2, ts + h / 2)
                k4 = self.rhs(Xs + h * k3, ts + h)
                rk4 = ca.Function("hysfuzz_rk4", [Xs, ts], [Xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)], {"cse": True})
                Xm, tm, pm = ca.MX.sym("X", self.nX), ca.MX.sym("t"), ca.MX.sym("p", 0, 1)
                Xn = rk4.mapaccum("hysfuzz_rk4_steps", M)(Xm, tm + h * ca.DM(np.arange(M)).T)[:, -1]
                io = ca.Function(f"hysfuzz_rk4_io_{M}", [Xm, tm, pm], [Xn, ca.densify(self.output_map(Xm, tm))],
                                 ["X", "t", "p"], ["X_next", "y"])
                self._rk[M] = _compiled.compile_loop(io)
        return self._rk[M]

    def _fixed_step_chunk(self, X0: np.ndarray, t: np.ndarray):
        """(X, Y) of one chunk by fixed-step RK4, rows 1..m, or None when it fails its check (module docstring)."""
        M = self.rk_steps()
        fine, coarse = self._rk_loop(M), self._rk_loop(M // 2)
        if fine is None or coarse is None:
            return None
        X, Y, _ = fine.run(X0, t)
        Xc, _, _ = coarse.run(X0, t)
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y)) and np.all(np.isfinite(Xc))):
            return None
        y, yc = X[:, 0], Xc[:, 0]
        if np.max(np.abs(y - yc)) > RK_CHECK * max(1.0, float(np.max(np.abs(y)))):
            return None
        return X[1:], Y[1:]

    def _use_jit(self, N: int) -> bool:
        flag = _sampled.compiled_loop_setting()
        return flag is True or (flag is None and N >= JIT_MIN_STEPS)

    def recorded_u(self, ua: np.ndarray, u_cmd: np.ndarray) -> np.ndarray:
        return ua

    def _buffers(self, m: int, jit: bool):
        """Zero-copy evaluation of the integrator over m steps and of the output map on m points.

        CasADi's ``Function.buffer`` reads and writes numpy memory directly: ``xf`` (nX x m, column-major) is
        exactly the rows k+1..k+m of the row-major trajectory, and so are the recorded signals; going through
        ``DM`` objects instead costs a Python list per chunk.
        """
        key = (m, bool(jit))
        if key not in self._bufs:
            F = self._integrator(m, jit)
            fb, ftrig = F.buffer()
            x0, p = np.zeros(self.nX), np.zeros(1)
            fb.set_arg(F.index_in("x0"), memoryview(x0))
            fb.set_arg(F.index_in("p"), memoryview(p))
            self._bufs[key] = (fb, ftrig, x0, p)
        return self._bufs[key]

    def _outputs(self, X: np.ndarray, t: np.ndarray, Y: np.ndarray, jit: bool = False) -> None:
        """Y[i] = output_map(X[i], t[i]) for the rows of X (all three C-contiguous)."""
        m = X.shape[0]
        key = (m, bool(jit))
        if key not in self._gbufs:
            G = self._compiled_output_map(m) if jit else None
            self._gbufs[key] = (G if G is not None else self._output_map_n(m)).buffer()
        gb, gtrig = self._gbufs[key]
        gb.set_arg(0, memoryview(X))
        gb.set_arg(1, memoryview(t))
        gb.set_res(0, memoryview(Y))
        gtrig()

    def run(self, X0: np.ndarray, t_grid: np.ndarray):
        with self._run_lock:
            return self._run(X0, t_grid)

    def _run(self, X0: np.ndarray, t_grid: np.ndarray):
        N = t_grid.size - 1
        t_grid = np.ascontiguousarray(t_grid, dtype=float)
        out = np.empty((N + 1, self.nX))
        out[0] = X0
        # the recorded signals, evaluated chunk by chunk on the integrator's output rows (mapping the output
        # Function over the whole trajectory afterwards costs more than the integration of a short run)
        ny = self.output_map.size1_out(0)
        Y = np.empty((N + 1, ny))
        Y[0] = np.asarray(self.output_map(X0, t_grid[0])).ravel()
        k = 0
        jit = self._use_jit(N)
        # chattering: after a chunk of more than CHATTER_STEPS CVODES steps per output step, fixed-step RK4
        fixed = blocked = False
        info: dict[str, Any] = {"fixed_step_from": None}
        while k < N:
            m = min(self.m, N - k)
            if fixed:
                got = self._fixed_step_chunk(out[k].copy(), t_grid[k : k + m + 1])
                if got is not None:
                    out[k + 1 : k + m + 1], Y[k + 1 : k + m + 1] = got
                    if info["fixed_step_from"] is None:
                        info["fixed_step_from"] = float(t_grid[k])
                    k += m
                    continue
                fixed, blocked = False, True  # the check failed: this chunk and the rest with CVODES
            # only full chunks run compiled: a shorter last chunk would need a second compilation
            fb, ftrig, x0, p = self._buffers(m, jit and m == self.m)
            x0[:] = out[k]
            p[0] = t_grid[k]
            fb.set_res(0, memoryview(out[k + 1 : k + m + 1]))
            try:
                ftrig()
            except RuntimeError:
                # keep what can be computed: redo the chunk one output step at a time up to the failure
                good, exc = self._step_until_failure(out[k].copy(), t_grid, k, m)
                if good:
                    out[k + 1 : k + 1 + len(good)] = good
                if exc is None:  # the restarted steps got through: carry on (with their recorded signals)
                    for j in range(m):
                        Y[k + 1 + j] = np.asarray(self.output_map(out[k + 1 + j], t_grid[k + 1 + j])).ravel()
                    k += m
                    continue
                k += len(good)
                m = 1
                msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else repr(exc)
                hint = (
                    "CVODES could not advance "
                    f"between t = {t_grid[k]:g} and {t_grid[k + m]:g} s ({msg}); the loop may be diverging "
                    "(see the state), or stiff beyond the step limit: raise max_num_steps, loosen rtol/atol, "
                    "increase tau or the controller's direction_width, or try mode='sampled'"
                )
                return out[: k + 1], (k + 1, "the integrator failed", hint), None, None, info
            if self._may_switch and not blocked:
                fixed = fb.stats()["nsteps"] > CHATTER_STEPS * m
            Xs = out[k + 1 : k + m + 1]
            self._outputs(Xs, t_grid[k + 1 : k + m + 1], Y[k + 1 : k + m + 1], jit and m == self.m)
            if not np.all(np.isfinite(Xs)):
                bad = int(np.argmax(~np.all(np.isfinite(Xs), axis=1)))
                hint = "the closed loop diverged: check the gains or enable projection"
                return out[: k + bad + 1], (k + bad + 1, "a state became non-finite", hint), None, None, info
            k += m
        return out, None, Y, None, info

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


def _load_or_build(kind: str, parts: list[str], build) -> ca.Function | None:
    """A jit-compiled Function from the disk cache, or ``build()`` saved there (binary embedded); None on failure.

    Named by a SHA-256 of ``parts`` (the model's serialisation, the options), the CasADi version and
    :data:`_JIT_VERSION`; written atomically, so concurrent processes building the same Function are harmless.
    """
    key = hashlib.sha256("\0".join([_JIT_VERSION, ca.__version__, kind, *parts]).encode()).hexdigest()
    path = _compiled.cache_dir() / f"{kind}_{key[:24]}.casadi"
    with _jit_lock, _jit_dir_lock():
        try:
            if path.exists():
                return _load_jit(path)
        except (OSError, RuntimeError):
            pass  # a damaged or foreign cache file: build afresh below
        # CasADi's integrator writes a copy of its generated C into the working directory whatever its jit
        # "directory" option says: build with the jit folder as the working directory (under the locks, once
        # per model and setting; the cached Function carries its binary). CasADi removes its own temporaries
        # (at the latest when the process ends): they are not touched here, or it warns that it cannot
        cwd = os.getcwd()
        try:
            os.chdir(_jit_dir())
            F = build()
        except RuntimeError:
            return None  # compilation failed: the caller falls back to the virtual machine
        finally:
            os.chdir(cwd)
        tmp: str | None = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            os.close(fd)
            F.save(tmp)
            os.chmod(tmp, 0o644)  # like the compiled loops: readable by other users of a shared cache
            os.replace(tmp, path)
        except (OSError, RuntimeError):
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
        return F


def _load_jit(path: Path) -> ca.Function:
    """``Function.load`` of a cached jit Function, without the copy of its binary it leaves behind.

    CasADi writes the embedded binary to a ``tmp_casadi_compiler_shell*.so`` in the jit folder and opens it,
    but never removes that file: it would pile up, one per process and Function. Once opened it is not needed
    (the library stays mapped), so the copies this load made are removed; the caller holds
    :func:`_jit_dir_lock`, so they are this process's.
    """
    jit_dir = _jit_dir()
    before = set(os.listdir(jit_dir))
    F = ca.Function.load(str(path))
    for name in set(os.listdir(jit_dir)) - before:
        if name.startswith("tmp_casadi_compiler_shell") and name.endswith(".so"):
            Path(jit_dir, name).unlink(missing_ok=True)
    return F


@contextlib.contextmanager
def _jit_dir_lock():
    """An exclusive lock of the jit folder across processes (``flock`` of ``jit/.lock``; none where the OS has
    no ``fcntl``): one process at a time builds into it or loads from it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(Path(_jit_dir(), ".lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
