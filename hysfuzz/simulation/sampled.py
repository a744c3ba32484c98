"""The ``sampled`` mode: zero-order hold, exact hysteresis update, RK4 plant; compiled to C when possible."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._validate import positive
from ..controllers.base import Controller
from ..errors import ParameterError
from ..scenario import Scenario
from . import compiled as _compiled
from ._setting import Setting, _Restore
from .loop import SX, _Loop

__all__ = ["sampled_plant_step", "use_compiled_loop", "compiled_loop_setting"]

#: Compile the sampled loop to C (see :mod:`hysfuzz.simulation.compiled`): None = whenever a C compiler is found,
#: False = always the CasADi virtual machine, True = compile (falls back to the VM if compilation fails).
#: Set it with :func:`use_compiled_loop`.
_COMPILE = Setting()


def use_compiled_loop(flag: bool | None) -> _Restore:
    """Choose how the ``sampled`` mode runs: compiled C loop or the CasADi virtual machine.

    Both give the same numbers to rounding (``tests/test_compiled.py``: 1e-12). The setting also governs the
    ``continuous`` mode's compiled right-hand side, Jacobian and outputs (:mod:`hysfuzz.simulation.continuous`):
    None compiles runs of at least ``JIT_MIN_STEPS`` output steps, True every run, False none. The setting is
    global (this process); runners built under one setting are cached apart from those of another.

    Parameters
    ----------
    flag : bool or None
        None (default): compile whenever a C compiler is found (continuous mode: for long runs); False: always
        the CasADi virtual machine; True: compile (falls back to the virtual machine if compilation fails).

    Returns
    -------
    context manager
        The setting is made at once; used in a ``with`` statement, the previous setting is restored at its end.

    Examples
    --------
    >>> import hysfuzz.simulation as sim
    >>> with sim.use_compiled_loop(False):  # doctest: +SKIP
    ...     res = hysfuzz.simulate(sc, mode="sampled")  # the CasADi virtual machine
    """
    return _COMPILE.set(flag)


def compiled_loop_setting() -> bool | None:
    """The current setting of :func:`use_compiled_loop` (None, True or False)."""
    return _COMPILE.value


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
    return plant_sample_expressions(scenario.plant, scenario.plant.hysteresis, Ts, M, x, h, u_prev, u, t)


def plant_sample_expressions(pl: Any, hy: Any, Ts: float, M: int, x: SX, h: SX, u_prev: SX, u: SX, t: SX):
    """One sample of the plant ``pl`` driven through the hysteresis ``hy`` (which may be a symbolic template,
    :meth:`hysfuzz.HysteresisModel.parametric`): ``(x_next, h_new, w)`` as in :func:`sampled_plant_step`."""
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


def initial_feedback(scenario: Scenario, x0: np.ndarray) -> np.ndarray:
    """The states of ``scenario``'s sensor and estimator at the start, from the output y(0) = x0[0] (noiseless);
    empty without output feedback. The tail of the sampled loop's initial state (also of a sweep's compiled
    template, whose runs differ in it: the noise seed)."""
    sensor, est = scenario.sensor, scenario.observer
    if est is None:
        return np.zeros(0)
    y0 = float(sensor.quantize(float(x0[0])))
    return np.concatenate([sensor.initial_state(y0), est.initial_state(y0)])


class _Sampled(_Loop):
    mode = "sampled"
    n_aux = 2  # the controller's direction memory m = [p, s_prev] (then the sensor's and estimator's states)

    @staticmethod
    def initial_aux(u0: float) -> np.ndarray:
        return Controller.initial_memory(u0)

    def initial_feedback(self, x0: np.ndarray) -> np.ndarray:
        """The sensor's and the estimator's states at the start, from the output y(0) = x0[0] (noiseless)."""
        return initial_feedback(self.sc, x0)

    def __init__(
        self, scenario: Scenario, ctrl: Controller, settings: dict[str, Any], params: SX | None = None
    ) -> None:
        sensor, est = scenario.sensor, scenario.observer
        if est is not None:
            self.n_aux = 2 + sensor.n_states + est.n_states
        super().__init__(scenario, ctrl, settings)
        Ts = settings["dt"]
        M = settings["substeps"]
        x, h, u_prev, z, aux = self.split(self.X)
        mem = aux[:2]
        t = self.t
        r = self.ref(t)
        if est is None:
            xc, feedback_next, estimate = x, [], []
        else:
            # output feedback (hysfuzz.estimation): measure y at t_k, estimate, the controller reads the estimate
            ns = sensor.n_states
            y_meas, qs_next = sensor.expressions(x[0], aux[2 : 2 + ns])
            xc, qe_next = est.estimate_expressions(aux[2 + ns :], y_meas, Ts, sensor.delay)
            feedback_next, estimate = [qs_next, qe_next], [xc]
        lim = scenario.limits
        if params is None:
            if lim is None:
                z_next, u, mem_next = ctrl.step_function(Ts)(z, xc, r, mem)
            else:  # the held value clamped, the hysteresis driven by it (hysfuzz.controllers.limits)
                z_next, u, mem_next = ctrl.step_function(Ts, lim)(z, xc, r, mem, u_prev)
        elif lim is None:
            # a parametric loop (hysfuzz.sweep) has free symbols, which a Function cannot hold: the same
            # expressions as Controller.step_function, inlined
            z_next, u, mem_next = ctrl.step_expressions(z, xc, r, mem, Ts)
        else:
            z_next, u, mem_next = ctrl.limited_step_expressions(z, xc, r, mem, Ts, lim, u_prev)
        s = mem_next[1]
        xk, h_new, w = _plant_sample_expressions(scenario, Ts, M, x, h, u_prev, u, t)
        X_next = ca.densify(ca.vertcat(xk, h_new, u, z_next, mem_next, *feedback_next))
        diag = ctrl.diagnostics(xc, z, r, s)
        # dense: the compiled loop reads plain arrays; the estimate (output feedback) after the diagnostics
        outs = ca.densify(ca.vertcat(u, s, w, r, *diag.values(), *estimate))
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

    @property
    def diagnostics_from(self) -> int:
        """Index of the first diagnostic in the recorded signals y = (u, s, omega, r (n + 1), diagnostics)."""
        return 4 + self.n

    def compiled(self) -> _compiled.CompiledLoop | None:
        """The compiled loop (built or loaded on first use), or None for the virtual machine (see use_compiled_loop)."""
        if _COMPILE.value is False:
            return None
        if self._loop is False:
            self._loop = _compiled.compile_loop(self.io, self.diagnostics_from)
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
