"""A NaN command is a failure, never a saturated number (no silent wrong result).

C's ``fmax(NaN, -u_max)`` is ``-u_max``: a saturation written with ``fmin``/``fmax`` turned a controller's NaN
command into ``-u_max`` and the run went on (example 1 with the controller below ran to t = 13.5 s on u = -10
before its states diverged). Every clamp is now :func:`hysfuzz.controllers.limits.clip`, which keeps the NaN, so
the state it enters is non-finite and every verb reports the failure at the sample where the command failed:
simulate (both modes), a sweep (fast and general paths) and the exported C (the step refuses the output and
holds the previous command).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hysfuzz as hf
from hysfuzz import codegen
from hysfuzz.controllers.base import Controller
from hysfuzz.controllers.limits import ActuatorLimits, clip
from hysfuzz.errors import SimulationError

T_NAN = 1.0  # s


class ClockNaN(Controller):
    """u = -5 (x1 - y_m) - (x2 - y_m') + 1e-3 sqrt(t_nan - clock): finite until the clock (z' = 1) passes t_nan,
    NaN from then on, with every state still finite at that sample."""

    name = "clock_nan"

    def __init__(self, t_nan: float = T_NAN) -> None:
        self.t_nan = float(t_nan)

    @property
    def n(self) -> int:
        return 2

    @property
    def blocks(self) -> dict[str, int]:
        return {"clock": 1}

    def initial_state(self) -> np.ndarray:
        return np.zeros(1)

    def law(self, x, z, r, s):
        return -5 * (x[0] - r[0]) - (x[1] - r[1]) + 1e-3 * ca.sqrt(self.t_nan - z[0])

    def rate(self, x, z, r, s):
        return ca.SX(1)


def _scenario(**kw):
    return hf.examples.example1().replace(controllers={"clock_nan": ClockNaN()}, **kw)


@pytest.mark.parametrize("lo, hi", [(-10.0, 10.0), (-np.inf, 10.0), (-10.0, np.inf), (-np.inf, np.inf)])
def test_clip_keeps_nan_and_equals_numpy_clip_elsewhere(lo, hi):
    u = ca.SX.sym("u")
    f = ca.Function("f", [u], [clip(u, lo, hi)])
    vals = [np.nan, np.inf, -np.inf, 0.0, 3.5, -3.5, 10.0, -10.0, 12.0, -12.0, 1e300, -1e300, 5e-324]
    got = np.array([float(f(v)) for v in vals])
    want = np.clip(np.array(vals), lo, hi)  # numpy's clip keeps NaN and clamps +-inf to the bounds
    np.testing.assert_array_equal(got, want)


def test_the_fmin_fmax_clamp_would_hide_the_nan():
    # the must-fail reference: the old form gives -u_max for a NaN command (so the tests below can fail)
    u = ca.SX.sym("u")
    old = ca.Function("old", [u], [ca.fmin(ca.fmax(u, -10.0), 10.0)])
    assert float(old(np.nan)) == -10.0
    lim = ActuatorLimits(10.0, 100.0)
    up = ca.SX.sym("up")
    new = ca.Function("new", [u, up], [lim.clamp_sampled(u, up, 1e-3)[0]])
    assert np.isnan(float(new(np.nan, 0.0))) and float(new(50.0, 0.0)) == 0.1 and float(new(-50.0, 9.95)) == 9.85
    tgt = ca.Function("tgt", [u], [lim.clamp_target(u)[0], lim.clamp_rate(u)])
    assert all(np.isnan(float(v)) for v in tgt(np.nan))


@pytest.mark.parametrize("limits", [{}, {"u_max": np.inf}, {"du_max": 50.0}])
def test_sampled_simulate_fails_at_the_nan_command(limits):
    sc = _scenario(**limits)
    with pytest.raises(SimulationError, match="the controller's command u became non-finite") as ei:
        hf.simulate(sc, "clock_nan", mode="sampled")
    err = ei.value
    assert err.time == pytest.approx(T_NAN)  # the sample at which the clock passed t_nan
    assert "u = nan at t = 1 s from finite states" in str(err)
    res = hf.simulate(sc, "clock_nan", mode="sampled", raise_on_failure=False)
    assert res.status == "failed" and res.t[-1] < T_NAN  # the good samples only: no NaN in the partial result
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u_cmd))
    assert np.all(np.abs(res.u_cmd) <= limits.get("u_max", 10.0) + 1e-12)


def test_continuous_simulate_fails_at_the_nan_command():
    sc = _scenario().replace(T=3.0)
    with pytest.raises(SimulationError) as ei:
        hf.simulate(sc, "clock_nan", mode="continuous")
    assert ei.value.time == pytest.approx(T_NAN, abs=2e-3)


@pytest.mark.parametrize("fast", [True, False])
def test_a_sweep_reports_the_nan_run_as_failed(fast):
    sc = _scenario().replace(T=3.0)
    res = hf.sweep(sc, [{"clock_nan.t_nan": T_NAN}, {"clock_nan.t_nan": 30.0}], controller="clock_nan",
                   progress=False, fast=fast)
    tab = res.table.sort_values("run")
    assert list(tab.status) == ["failed", "ok"]
    assert "command u became non-finite" in tab.error.iloc[0]
    assert np.isnan(tab.mse.iloc[0]) and np.isfinite(tab.mse.iloc[1])
    # the ok run: the general path's number
    ok = hf.simulate(sc.replace(controllers={"clock_nan": ClockNaN(30.0)}), "clock_nan", mode="sampled")
    assert tab.mse.iloc[1] == pytest.approx(ok.mse(), rel=1e-12)


def test_the_exported_step_refuses_a_nan_command(compiler, tmp_path):
    sc = _scenario()
    ctrl = sc.controller("clock_nan")
    res = codegen.export(ctrl, tmp_path / "gen", 1e-3, scenario=sc)
    lib = codegen.compile_library(res, tmp_path / "lib.so", cc=compiler)
    c = codegen.CompiledController(lib, res.name, res.manifest)
    c.init()
    r = np.asarray(sc.reference.function(2)(0.0)).ravel()
    rc, u0 = c.step(sc.x0, r)
    assert rc == 0 and np.isfinite(u0) and abs(u0) <= 10.0
    c.z = np.array([2.0])  # the clock past t_nan: the law gives NaN
    rc, u = c.step(sc.x0, r)
    assert rc == 3 and u == u0  # <NAME>_ERR_OUTPUT, the previous command held (the old clamp returned -10, OK)
    assert c.state.n_rejected == 1


def test_the_projection_floor_keeps_a_nan():
    # Projection's theta_g >= eps floor used fmax, which turned a NaN estimate into eps (example 3's projection)
    ctrl = hf.examples.example3().controller("iafc")
    z = ca.SX.sym("z", ctrl.n_states)
    f = ca.Function("proj", [z], [ctrl.project(z)])
    z0 = ctrl.initial_state().copy()
    i = ctrl.blocks["theta_f"] + 3
    z0[i] = np.nan
    out = np.asarray(f(z0)).ravel()
    assert np.isnan(out[i]) and np.all(np.isfinite(np.delete(out, i)))
    z0[i] = -1.0  # below the floor: raised to eps, as before
    assert float(np.asarray(f(z0)).ravel()[i]) == ctrl.projection.eps


@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_a_nan_command_at_the_last_sample_fails_the_run(mode):
    # the clock passes t_nan only at t = T: the last sample's command is NaN and no state ever holds it (the run
    # ends there), so a check of the states alone would call the run ok with a NaN in u
    T = 2.0
    sc = _scenario().replace(T=T, controllers={"clock_nan": ClockNaN(T - 5e-4)})
    # sampled: the command at t = T is the NaN; continuous: the clock passes t_nan inside the last output step,
    # where CVODES meets the NaN in the right-hand side and stops
    what = "the controller's command u became non-finite" if mode == "sampled" else "the integrator failed"
    with pytest.raises(SimulationError, match=what) as ei:
        hf.simulate(sc, "clock_nan", mode=mode)
    assert ei.value.time == pytest.approx(T)
    part = ei.value.partial
    assert part.status == "failed" and np.all(np.isfinite(part.u_cmd)) and part.t[-1] < T
    # and a sweep's row (fast path: a non-finite max |u| in the accumulators goes to simulate, which refuses it)
    tab = hf.sweep(sc, [{"clock_nan.t_nan": T - 5e-4}, {"clock_nan.t_nan": 30.0}], controller="clock_nan",
                   mode=mode, progress=False).table.sort_values("run")
    assert list(tab.status) == ["failed", "ok"] and what in tab.error.iloc[0]


def test_a_failing_continuous_run_does_not_flood_stderr(capfd):
    # CasADi printed "NaN detected" once per failed evaluation (over a hundred lines here); the error says it once
    sc = _scenario().replace(T=2.0)
    with pytest.raises(SimulationError, match="the integrator failed"):
        hf.simulate(sc, "clock_nan", mode="continuous")
    err = capfd.readouterr().err
    assert "NaN detected" not in err
