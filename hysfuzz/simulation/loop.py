"""The base of both simulation modes: the closed loop's state layout and its output map."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..controllers.base import Controller
from ..scenario import Scenario
from .result import SimulationResult

SX = ca.SX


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
        #: states estimated (output feedback, recorded after the diagnostics): n with an observer, else 0
        self.n_estimate = 0 if scenario.observer is None else pl.n
        self._output_maps: dict[int, ca.Function] = {}

    def _output_map_n(self, n: int) -> ca.Function:
        if n not in self._output_maps:
            self._output_maps[n] = self.output_map.map(n)
        return self._output_maps[n]

    def initial_feedback(self, x0: np.ndarray) -> np.ndarray:
        """The states of the sensor and the estimator at the start (none without output feedback)."""
        return np.zeros(0)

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
        i_est = 4 + self.n + len(self.diagnostic_names)
        x_hat = out[i_est : i_est + self.n_estimate].T.copy() if self.n_estimate else None
        n, nh = self.n, self.nh
        x, ua, z = X[:, :n], X[:, n + nh], X[:, n + nh + 1 : n + nh + 1 + self.nz]
        return SimulationResult(
            t=t, x=x, u=self.recorded_u(ua, u_cmd), u_cmd=u_cmd, s=s, omega=w, r=r, z=z, diagnostics=diag,
            blocks=dict(self.ctrl.blocks), scenario=self.sc.name, controller=self.ctrl.name,
            mode=self.mode, settings=settings, wall_s=wall, x_hat=x_hat,
        )
