"""The batched loop (B runs, runs innermost, vectorised libm) against the scalar compiled loop, lane by lane."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from hysfuzz.simulation import batched
from hysfuzz.simulation.batched import batched_loop_setting, compile_batched, use_batched_loop
from hysfuzz.sweeps import params as SP
from hysfuzz.sweeps.runner import _Spec, _Template

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")

T_STEPS = 2000  # 2 s at 1 kHz: cheap, and long enough for the adaptive laws to move every state


@pytest.fixture(scope="module")
def setup():
    spec = _Spec(source="example1", controller="iafc", mode="sampled", sim={}, after=0.0, threads=1,
                 trajectories=False)
    # without the actuator bound, so that a huge initial state overflows (the failing-lane test below)
    tpl = _Template(spec, ["a"], [], {"seed": 1, "u_max": float("inf")}, {}, {})
    loop = compile_batched(tpl.runner.io, track_from=tpl.runner.diagnostics_from)  # as the sweeps compile it
    assert loop is not None and loop.track_from == tpl.loop.track_from
    rng = np.random.default_rng(5)
    X0, P = [], []
    for _ in range(loop.B - 1):  # one lane short of a full batch: the padding must not leak into results
        a, seed = rng.uniform(0.5, 1.5), int(rng.integers(0, 10_000))
        run = SP.setup("example1", "iafc", {"a": a, "seed": seed, "u_max": float("inf")})  # the construction path
        sc, ctrl, x = run.scenario, run.controller, run.X0
        X0.append(np.concatenate([x, ctrl.initial_memory(x[sc.plant.n + sc.plant.hysteresis.n_states])]))
        P.append([a])
    return tpl, loop, np.array(X0), np.array(P), 1e-3 * np.arange(T_STEPS + 1)


def _rel(a, b):
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def test_every_lane_agrees_with_the_scalar_loop_to_1e_10(setup):
    tpl, loop, X0, P, t = setup
    Xf, acc = loop.run(X0, t, P, t_after=1.0)
    assert Xf.shape == X0.shape and acc.shape == (X0.shape[0], loop.n_acc)
    for i in range(X0.shape[0]):
        Xs, _, a = tpl.loop.run(X0[i], t, P[i], store=False, t_after=1.0)
        assert _rel(acc[i, :6], a[:6]) < 1e-10  # sums of e^2, counts, max |e|, |u|, |X|
        assert acc[i, 6] == a[6] == -1
        d0 = 7 + 2 * loop.track_from  # min / max of every diagnostic; NaN (not tracked) in both before them
        assert np.all(np.isnan(acc[i, 7:d0])) and np.all(np.isnan(a[7:d0]))
        assert _rel(acc[i, d0:], a[d0:]) < 1e-10
        assert np.max(np.abs(Xf[i] - Xs) / np.maximum(np.abs(Xs), 1e-8)) < 1e-10


def test_the_agreement_check_sees_a_changed_parameter(setup):
    tpl, loop, X0, P, t = setup
    _, acc = loop.run(X0, t, P * (1 + 1e-5))  # a change of 1e-5 in a
    _, _, a = tpl.loop.run(X0[0], t, P[0], store=False)
    assert _rel(acc[0, :1], a[:1]) > 1e-10


def test_a_failing_lane_is_reported_on_its_own_lane(setup):
    tpl, loop, X0, P, t = setup
    X0 = X0.copy()
    X0[2, 1] = np.nan  # lane 2 starts non-finite
    X0[4, 0] = 1e300  # lane 4 overflows within a few samples
    _, acc = loop.run(X0, t, P)
    _, _, ref = tpl.loop.run(X0[4], t, P[4], store=False)
    assert acc[2, 6] == 0
    assert acc[4, 6] == ref[6] >= 0
    others = [i for i in range(X0.shape[0]) if i not in (2, 4)]
    assert np.all(acc[others, 6] == -1)
    _, clean = loop.run(setup[2], t, P)
    assert _rel(acc[others, 0], clean[others, 0]) == 0  # the failures leave the other lanes bit for bit


def test_the_vector_math_library_is_called(setup):
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("no objdump")
    _, loop, *_ = setup
    text = subprocess.run([objdump, "-d", str(loop.path)], capture_output=True, text=True).stdout
    assert re.search(r"_ZGV[bcde]N\d+v_exp", text) and re.search(r"_ZGV[bcde]N\d+v_sin", text)


def test_batch_size_and_flag_are_checked(setup):
    _, loop, X0, P, t = setup
    with pytest.raises(ValueError, match="batch holds"):
        loop.run(np.zeros((loop.B + 1, X0.shape[1])), t)
    before = batched_loop_setting()
    with use_batched_loop(False):
        assert batched_loop_setting() is False
    assert batched_loop_setting() is before
    from hysfuzz.errors import ParameterError

    with pytest.raises(ParameterError, match="flag"):
        use_batched_loop("yes")
    assert batched.LANES == loop.B


def test_a_batched_sweep_gives_the_per_run_sweeps_metrics():
    from hysfuzz.sweeps import integers, sweep, uniform

    params = {"plant.a": uniform(0.5, 1.5), "seed": integers(0, 10_000)}
    kw = dict(runs=11, progress=False, T=2.0, processes=False)  # 11: a full batch and a partial one
    with use_batched_loop(None):
        a = sweep("example1", params, **kw).table
    with use_batched_loop(False):
        b = sweep("example1", params, **kw).table
    assert list(a.run) == list(b.run) and (a.status == "ok").all()
    for m in ("mse", "mse_after", "max_abs_e", "max_abs_u"):
        assert _rel(a[m].to_numpy(), b[m].to_numpy()) < 1e-10, m


def test_min_max_report_a_nan_of_any_sample_on_every_lane():
    # the synthetic io of test_compiled (diagnostic d1 = sqrt(t - 0.5): NaN for the first half, d2 NaN after):
    # the batched loop's branch-free min / max give the scalar loop's NaN where a lane saw one
    import casadi as ca

    from hysfuzz.simulation import compiled

    X, t_, p = ca.SX.sym("X", 1), ca.SX.sym("t"), ca.SX.sym("p", 1)
    y = ca.vertcat(X[0], 0, 0, ca.sin(t_), ca.cos(t_), p[0] * ca.sqrt(t_ - 0.5), ca.sqrt(0.5 - t_) + p[0],
                  p[0] * ca.cos(3 * t_))
    io = ca.Function("nan_io_b", [X, t_, p], [X * 0.5, y], ["X", "t", "p"], ["X_next", "y"])
    loop, scalar = compile_batched(io, track_from=5), compiled.compile_loop(io, track_from=5)
    assert loop is not None and scalar is not None
    t = np.linspace(0.0, 1.0, 101)
    P = np.arange(1.0, loop.B + 1.0).reshape(-1, 1)
    _, acc = loop.run(np.ones((loop.B, 1)), t, P)
    for lane in range(loop.B):
        _, _, ref = scalar.run(np.ones(1), t, P[lane], store=False)
        np.testing.assert_array_equal(acc[lane], ref)  # NaN where NaN, the same numbers elsewhere
        assert np.isnan(acc[lane, 7 + 2 * 5]) and np.isnan(acc[lane, 7 + 2 * 6])
        assert acc[lane, 7 + 2 * 7] == P[lane, 0] * np.cos(3.0)  # min of p cos(3t) on [0, 1]: at t = 1


# -- two and more loop parameters per lane (#23): a lane that read another lane's parameters must fail here ------
SWEPT = ("a", "gamma1", "gamma2")  # a builder keyword and two controller arguments: three loop inputs


@pytest.fixture(scope="module")
def setup3():
    spec = _Spec(source="example1", controller="iafc", mode="sampled", sim={}, after=0.0, threads=1,
                 trajectories=False)
    tpl = _Template(spec, ["a"], ["gamma1", "gamma2"], {"seed": 1}, {}, {"gamma1": 35.0, "gamma2": 1.0})
    assert tpl.names == list(SWEPT)
    loop = compile_batched(tpl.runner.io, track_from=tpl.runner.diagnostics_from)
    assert loop is not None and loop.n_p == 3
    # a grid of the three parameters, every lane with values of its own on each (no two lanes share one)
    grid = [(a, g1, g2) for a in (0.7, 1.3) for g1 in (20.0, 50.0) for g2 in (0.5, 2.0)][: loop.B]
    grid = [(a + 0.01 * i, g1 + i, g2 + 0.03 * i) for i, (a, g1, g2) in enumerate(grid)]
    X0 = []
    for a, g1, g2 in grid:  # each run's initial state from its own construction path
        run = SP.setup("example1", "iafc", {"a": a, "seed": 1, "iafc.gamma1": g1, "iafc.gamma2": g2})
        sc, ctrl, x = run.scenario, run.controller, run.X0
        X0.append(np.concatenate([x, ctrl.initial_memory(x[sc.plant.n + sc.plant.hysteresis.n_states])]))
    return tpl, loop, np.array(X0), np.array(grid), 1e-3 * np.arange(T_STEPS + 1)


def test_every_lane_of_a_grid_of_three_loop_parameters_is_its_scalar_run(setup3):
    tpl, loop, X0, P, t = setup3
    Xf, acc = loop.run(X0, t, P, t_after=1.0)
    scalar = [tpl.loop.run(X0[i], t, P[i], store=False, t_after=1.0) for i in range(len(P))]
    for i, (Xs, _, a) in enumerate(scalar):
        assert _rel(acc[i, :6], a[:6]) < 1e-10, i
        d0 = 7 + 2 * loop.track_from
        assert _rel(acc[i, d0:], a[d0:]) < 1e-10, i
        assert np.max(np.abs(Xf[i] - Xs) / np.maximum(np.abs(Xs), 1e-8)) < 1e-10, i
    # the comparison separates the lanes: each parameter, moved to its neighbour lane's value, changes the run
    for j in range(P.shape[1]):
        Q = P.copy()
        Q[:, j] = np.roll(P[:, j], -1)
        _, moved = loop.run(X0, t, Q, t_after=1.0)
        assert all(_rel(moved[i, :1], scalar[i][2][:1]) > 1e-8 for i in range(len(P))), SWEPT[j]


def test_the_scalar_run_of_a_lane_is_the_construction_paths_run(setup3):
    # the reference of the lanes: the scalar template at a lane's values equals simulate of the objects built
    # by hand (the template's inputs are the named parameters, in order)
    import hysfuzz as h

    tpl, loop, X0, P, t = setup3
    a, g1, g2 = P[-1]
    sc = h.examples.example1(seed=1, a=a)
    ctrl = sc.controller("iafc").replace(gamma1=g1, gamma2=g2)
    direct = h.simulate(sc, ctrl, mode="sampled", T=t[-1], dt=1e-3)
    _, _, acc = tpl.loop.run(X0[-1], t, P[-1], store=False)
    assert _rel(np.array([acc[0] / t.size]), np.array([direct.mse()])) < 1e-9


def test_a_batched_grid_of_three_loop_parameters_gives_the_per_run_metrics():
    from hysfuzz.sweeps import sweep

    grid = {"plant.a": [0.8, 1.25], "iafc.gamma1": [22.0, 48.0], "iafc.gamma2": [0.4, 1.9], "seed": [3]}
    kw = dict(progress=False, T=2.0, processes=False, mode="sampled", chunk_size=8)  # one chunk: one batch
    with use_batched_loop(None):
        a = sweep("example1", grid, **kw).table
    with use_batched_loop(False):
        b = sweep("example1", grid, **kw).table
    assert len(a) == 8 and (a.status == "ok").all() and list(a.run) == list(b.run)
    for m in ("mse", "mse_after", "max_abs_e", "max_abs_u"):
        assert _rel(a[m].to_numpy(), b[m].to_numpy()) < 1e-10, m
    assert a["mse"].nunique() == 8  # every run its own
