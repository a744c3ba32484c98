"""The ``continuous`` mode with output feedback: CVODES between the sample instants, the controller sampled.

With a sensor and an observer (``docs/output-feedback.md``) the controller can only act on measurements, which
exist at the sample instants :math:`t_k = k\\,T_s` (``dt``). This runner therefore treats the loop as a
sampled-data system:

- at :math:`t_k`: the sensor measures :math:`y(t_k)` (noise, quantization, delay), the observer updates, and the
  controller's *sampled* step (:meth:`hysfuzz.Controller.step_function`, the sampled mode's: explicit Euler of
  the adaptive laws, the sampled direction detector, and under actuator limits the clamp of the command against
  the previous command) gives the command :math:`u_k` and :math:`z_{k+1}` from the estimate;
- over :math:`[t_k, t_{k+1})`: CVODES integrates the plant (1), the hysteresis and the actuator
  :math:`\\tau \\dot u_a = u_k - u_a` (with the continuous mode's exact clamps of the target and the rate) with
  :math:`u_k` held.

So it is the sampled mode with the plant and the actuator in continuous time (CVODES at ``rtol``/``atol``, the
actuator lag ``tau``) instead of RK4 and a zero-order hold of u itself; the recorded ``u`` is the actuator state,
``u_cmd`` the held command. One integrator call per sample (Python loop): slower than the compiled sampled loop.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..controllers.base import Controller
from ..scenario import Scenario
from .loop import SX, _Loop


class _Hybrid(_Loop):
    mode = "continuous"

    def __init__(self, scenario: Scenario, ctrl: Controller, settings: dict[str, Any]) -> None:
        sensor, est = scenario.sensor, scenario.observer
        self.n_aux = 3 + sensor.n_states + est.n_states  # [p, s_prev], the held command, sensor, observer
        super().__init__(scenario, ctrl, settings)
        Ts, tau = settings["dt"], settings["tau"]
        pl, hy = scenario.plant, scenario.plant.hysteresis
        x, h, ua, z, aux = self.split(self.X)
        mem, u_held = aux[:2], aux[2]
        ns = sensor.n_states
        t = self.t
        r = self.ref(t)
        y_meas, qs_next = sensor.expressions(x[0], aux[3 : 3 + ns])
        x_hat, qe_next = est.estimate_expressions(aux[3 + ns :], y_meas, Ts, sensor.delay)
        lim = scenario.limits
        if lim is None:
            z_next, u, mem_next = ctrl.step_function(Ts)(z, x_hat, r, mem)
        else:
            z_next, u, mem_next = ctrl.step_function(Ts, lim)(z, x_hat, r, mem, u_held)
        s = mem_next[1]
        w = hy.output(ua, h)
        diag = ctrl.diagnostics(x_hat, z, r, s)
        outs = ca.densify(ca.vertcat(u, s, w, r, *diag.values(), x_hat))
        # the discrete part: (X_k, t_k) -> (z_{k+1}, u_k, memory, sensor and observer states; recorded signals)
        disc = ca.densify(ca.vertcat(z_next, mem_next, u, qs_next, qe_next))
        self.discrete = ca.Function("hybrid_discrete", [self.X, t], [disc, outs])
        self.output_map = ca.Function("hybrid_outputs", [self.X, t], [outs])
        # the continuous part: [x, h, u_a] over one sample with u_k held, the sample's start as a parameter
        xs = SX.sym("xs", self.n + self.nh + 1)
        p = SX.sym("p", 2)  # [t_k, u_k]
        tl = SX.sym("t_local")
        xc, hc, uc = xs[: self.n], xs[self.n : self.n + self.nh], xs[self.n + self.nh]
        if lim is None:
            uadot = (p[1] - uc) / tau
        else:
            target, _ = lim.clamp_target(p[1])
            uadot = lim.clamp_rate((target - uc) / tau)
        ode = ca.vertcat(pl.rhs(xc, hy.output(uc, hc), tl + p[0]), hy.state_rate(uc, uadot, hc), uadot)
        opts: dict[str, Any] = {"abstol": settings["atol"], "reltol": settings["rtol"],
                                "max_num_steps": settings["max_num_steps"], "show_eval_warnings": False,
                                # CVODES's own messages off, as in the continuous mode: the SimulationError says it
                                "disable_internal_warnings": True}
        if settings["max_step"] is not None:
            opts["max_step_size"] = settings["max_step"]
        self.integrator = ca.integrator("hybrid_plant", "cvodes", {"x": xs, "p": p, "t": tl, "ode": ode}, 0.0, Ts,
                                        opts)

    @staticmethod
    def initial_aux(u0: float) -> np.ndarray:
        return np.concatenate([Controller.initial_memory(u0), [float(u0)]])

    def initial_feedback(self, x0: np.ndarray) -> np.ndarray:
        sensor, est = self.sc.sensor, self.sc.observer
        y0 = float(sensor.quantize(float(x0[0])))
        return np.concatenate([sensor.initial_state(y0), est.initial_state(y0)])

    def recorded_u(self, ua: np.ndarray, u_cmd: np.ndarray) -> np.ndarray:
        return ua

    def run(self, X0: np.ndarray, t_grid: np.ndarray):
        N = t_grid.size - 1
        nc = self.n + self.nh + 1
        i = nc + self.nz  # the controller's state starts at nc, the auxiliary states at i
        out = np.empty((N + 1, self.nX))
        out[0] = X0
        Y = np.empty((N + 1, self.output_map.size1_out(0)))
        for k in range(N + 1):
            d, y = self.discrete(out[k], t_grid[k])
            d, Y[k] = np.asarray(d).ravel(), np.asarray(y).ravel()
            if k == N:
                break
            z_next, mem_next, u = d[: self.nz], d[self.nz : self.nz + 2], d[self.nz + 2]
            try:
                xf = np.asarray(self.integrator(x0=out[k, :nc], p=[t_grid[k], u])["xf"]).ravel()
            except RuntimeError as exc:
                msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else repr(exc)
                hint = (f"CVODES could not advance between t = {t_grid[k]:g} and {t_grid[k + 1]:g} s ({msg}); the "
                        "loop may be diverging (see the state), or try mode='sampled'")
                return out[: k + 1], (k + 1, "the integrator failed", hint), Y[: k + 1], None
            out[k + 1, :nc] = xf
            out[k + 1, nc:i] = z_next
            out[k + 1, i:] = np.concatenate([mem_next, [u], d[self.nz + 3 :]])
            if not np.all(np.isfinite(out[k + 1])):
                hint = "the closed loop diverged: check the gains, the observer, or enable projection"
                return out[: k + 2], (k + 2, "a state became non-finite", hint), Y[: k + 1], None
        return out, None, Y, None
