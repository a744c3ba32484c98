"""The ``continuous`` mode: actuator state, continuous direction detector, one CasADi ODE integrated by CVODES."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..controllers.base import Controller, smooth_sign
from ..scenario import Scenario
from .loop import SX, _Loop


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
        v = ctrl.direction_signal(x, z, r)
        band = float(ctrl.direction_band)
        # play operator of half-width `band` on v, relaxed with time constant tau_s; s is the side v is on
        pdot = (ca.fmin(ca.fmax(vf, v - band), v + band) - vf) / settings["tau_s"]
        s = smooth_sign(v - vf, settings["sign_eps"])
        u = ctrl.law(x, z, r, s)
        lim = scenario.limits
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
