"""hysfuzz.sweeps: grids, draws, the compiled fast path against simulate(), failures, resume, executors, Dask."""

from __future__ import annotations

import sqlite3
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import hysfuzz as h
import hysfuzz.sweeps as SW
from hysfuzz.errors import OutputExistsError, ParameterError
from hysfuzz.sweeps import runner

T = 2.0  # short runs keep the file fast; the sweep is the same for 20 s


def _direct(a: float, seed: int, gamma1: float = 35.0, x00: float = 0.3) -> h.SimulationResult:
    sc = h.examples.example1(seed=seed, a=a)
    ctrl = sc.controller("iafc").replace(gamma1=gamma1)
    return h.simulate(sc, ctrl, mode="sampled", T=T, x0=[x00, 0.0])


def test_grid_matches_simulate():
    res = SW.sweep("example1", {"plant.a": [0.6, 1.3], "seed": [0, 2], "iafc.gamma1": [35.0, 20.0]},
                   T=T, progress=False)
    tab = res.table
    assert len(tab) == 8 and list(tab["run"]) == list(range(8)) and (tab["status"] == "ok").all()
    assert list(tab.columns[:4]) == ["run", "plant.a", "seed", "iafc.gamma1"]
    for _, row in tab.iterrows():
        r = _direct(row["plant.a"], int(row["seed"]), row["iafc.gamma1"])
        assert row["mse"] == pytest.approx(r.mse(), rel=1e-10)
        assert row["mse_after"] == pytest.approx(r.mse(after=1.0), rel=1e-10)
        assert row["max_abs_e"] == pytest.approx(np.max(np.abs(r.e)), rel=1e-12)
        assert row["max_abs_u"] == pytest.approx(np.max(np.abs(r.u_cmd)), rel=1e-12)


def test_random_draws_are_reproducible_and_runtime_parameters_apply():
    params = {"plant.a": SW.uniform(0.5, 1.5), "x0[0]": SW.normal(0.3, 0.05), "seed": SW.integers(0, 50)}
    r1 = SW.sweep("example1", params, runs=4, seed=7, T=T, progress=False)
    r2 = SW.sweep("example1", params, runs=4, seed=7, T=T, progress=False, workers=1)
    np.testing.assert_array_equal(r1.table["mse"], r2.table["mse"])
    rng = np.random.default_rng(7)
    a, x00, seed = rng.uniform(0.5, 1.5), rng.normal(0.3, 0.05), int(rng.integers(0, 50))
    row = r1.table.iloc[0]
    assert (row["plant.a"], row["x0[0]"], row["seed"]) == (a, x00, seed)
    assert row["mse"] == pytest.approx(_direct(a, seed, x00=x00).mse(), rel=1e-10)


def test_trajectories_and_continuous_mode_use_simulate():
    res = SW.sweep("example1", {"seed": [0, 1]}, trajectories=True, T=T, progress=False)
    assert sorted(res.trajectories) == [0, 1]
    assert res.table["mse"].iloc[1] == res.trajectories[1].mse()
    rc = SW.sweep("example1", {"seed": [1]}, mode="continuous", T=0.5, progress=False)
    direct = h.simulate(h.examples.example1(seed=1), T=0.5)
    assert rc.table["mse"].iloc[0] == direct.mse()


def test_a_failing_run_is_recorded_and_the_sweep_goes_on():
    res = SW.sweep("example1", {"x0[0]": [0.3, 2e8, 0.2], "seed": [0]}, T=T, progress=False)
    tab = res.table
    assert list(tab["status"]) == ["ok", "failed", "ok"]
    assert "exceeded state_bound" in tab["error"].iloc[1]
    assert np.isnan(tab["mse"].iloc[1]) and np.isfinite(tab["mse"].iloc[2])
    assert len(res.failed) == 1
    bad = SW.sweep("example1", {"seed": [0, -1]}, T=T, progress=False).table
    assert bad["status"].iloc[1] == "failed" and "seed" in bad["error"].iloc[1]


def test_bad_arguments_before_any_run(tmp_path):
    with pytest.raises(ParameterError, match="mode"):
        SW.sweep("example1", {"seed": [0]}, mode="fast")
    with pytest.raises(ParameterError, match="example must be one of|scenario must be one of"):
        SW.sweep("example9", {"seed": [0]})
    with pytest.raises(ParameterError, match="runs"):
        SW.sweep("example1", {"plant.a": SW.uniform(0, 1)})
    with pytest.raises(ParameterError, match="unknown simulate option"):
        SW.sweep("example1", {"seed": [0]}, Tmax=3)
    with pytest.raises(ParameterError, match="seed"):
        SW.sweep("example1", {"seed": [-1]})
    with pytest.raises(ParameterError, match="uniform"):
        SW.uniform(2, 1)
    out = tmp_path / "s.csv"
    out.write_text("x\n")
    with pytest.raises(OutputExistsError):
        SW.sweep("example1", {"seed": [0]}, out=out, resume=False)


def test_interrupted_sweep_resumes_from_the_store(tmp_path, monkeypatch):
    out = tmp_path / "sweep.csv"
    params = {"plant.a": [0.5, 0.75, 1.0, 1.25, 1.5]}
    full = SW.sweep("example1", params, out=out, T=T, progress=False, chunk_size=2)
    assert len(out.read_text().splitlines()) == 6
    store = tmp_path / "sweep.sweep.sqlite"
    con = sqlite3.connect(store)
    with con:  # an interruption: runs 2-4 never finished
        con.execute("UPDATE runs SET state = 'todo', mse = NULL WHERE run >= 2")
    con.close()
    calls = []
    real = runner._one
    monkeypatch.setattr(runner, "_one", lambda spec, i, p: calls.append(i) or real(spec, i, p))
    again = SW.sweep("example1", params, out=out, T=T, progress=False)
    assert sorted(calls) == [2, 3, 4]
    np.testing.assert_allclose(again.table["mse"], full.table["mse"], rtol=1e-15)
    assert len(out.read_text().splitlines()) == 6
    # a different sweep in the same output is refused
    with pytest.raises(ParameterError, match="holds another sweep"):
        SW.sweep("example1", {"plant.a": [9.0]}, out=out, T=T, progress=False)
    # force starts afresh
    SW.sweep("example1", {"seed": [0]}, out=out, force=True, T=T, progress=False)
    assert out.read_text().splitlines()[0].startswith("run,seed,")


def test_any_executor_gives_the_local_result():
    params = {"plant.a": [0.8, 1.2], "seed": [0, 1]}
    local = SW.sweep("example1", params, T=T, progress=False)
    with ThreadPoolExecutor(2) as ex:
        other = SW.sweep("example1", params, T=T, progress=False, executor=ex, chunk_size=1)
    np.testing.assert_array_equal(local.table["mse"], other.table["mse"])


def _message(fn) -> str:
    with pytest.raises(ParameterError) as ei:
        fn()
    return str(ei.value)


@pytest.mark.parametrize("T, dt", [(0.0, 1e-3), (-1.0, 1e-3), (1e-6, 1e-3), (float("nan"), 1e-3),
                                   (float("inf"), 1e-3), (1.0, 0.0), (1.0, 3e-3)])
def test_a_sweep_refuses_every_horizon_run_refuses_with_the_same_message(T, dt):
    from hysfuzz.reproduction import run_example

    expected = _message(lambda: run_example("example1", "iafc", mode="sampled", T=T, dt=dt))
    got = _message(lambda: SW.sweep("example1", {"seed": [0]}, T=T, dt=dt, progress=False))
    assert got == expected


def test_bad_values_grids_and_run_counts_are_refused_before_any_run(monkeypatch):
    calls = []
    monkeypatch.setattr(runner, "_one", lambda *a: calls.append(a))
    from hysfuzz.sweeps import distributions

    monkeypatch.setattr(distributions, "_memory_bytes", lambda: 8 * 1024**3)  # the same on every machine
    for params, kw, msg in [
        ({"plant.a": [1.0, float("nan")]}, {}, r"parameters\['plant.a'\] must be finite"),
        ({"x0": [[0.3, float("inf")]]}, {}, r"parameters\['x0'\] must be finite"),
        ({"plant.a": [1.0, 1.0]}, {}, "more than once"),
        ({"plant.a": SW.uniform(0.5, 1.5)}, {"runs": 99_999_999_999}, r"runs must be at most 1e\+07"),
        ({"seed": range(10**6), "plant.a": [float(i) for i in range(10**6)]}, {}, r"at most 1e\+07"),
        ({"plant.a": SW.uniform(0.5, 1.5)}, {"runs": 9_000_000}, "do not fit in memory"),  # 18 GB > 8 GiB / 2
        ({"plant.a": SW.uniform(0.5, 1.5)}, {"runs": 0}, "positive integer"),
    ]:
        with pytest.raises(ParameterError, match=msg):
            SW.sweep("example1", params, progress=False, **kw)
    assert calls == []


def test_a_name_that_cannot_be_applied_is_refused_listing_those_that_can():
    msg = _message(lambda: SW.sweep("example1", {"abc.cc": [1.0], "x0[2]": [0.0], "iafc.gamma1": [3.0]},
                                    controller="abc", progress=False))
    assert "'abc.cc'" in msg and "'x0[2]'" in msg and "iafc.gamma1 (a parameter of iafc, but the sweep runs abc)" in msg
    for name in ("abc.c", "abc.gamma", "abc.c[i] (i < 2)", "z0[i] (i < 3)", "omega0", "seed (or plant.seed)"):
        assert name in msg
    msg = _message(lambda: SW.sweep("example3", {"seed": [0]}, progress=False))
    assert "'seed'" in msg and "projection_eps" in msg and "iafc.theta_g0[i] (i < 25)" in msg
    sc = h.examples.example1()
    msg = _message(lambda: SW.sweep(sc, {"a": [1.0]}, progress=False))
    assert "'a'" in msg and "iafc.gamma1" in msg
    msg = _message(lambda: SW.sweep(lambda p: h.examples.example1(seed=p["seed"]), {"seed": [0], "typo": [1]},
                                    progress=False))
    assert "'typo'" in msg and "any key your build(params) reads" in msg
    # and a name that can be applied is not refused
    SW.sweep(lambda p: h.examples.example1(**p), {"seed": [0], "a": [1.0]}, T=0.1, progress=False)


def test_the_issue_case_abc_c_reaches_the_run():
    res = SW.sweep("example1", {"abc.c": [5, 15, 30]}, controller="abc", progress=False, T=2.0)
    sc = h.examples.example1()
    direct = [h.simulate(sc, sc.controller("abc").replace(c=c), mode="sampled", T=2.0).mse() for c in (5, 15, 30)]
    np.testing.assert_allclose(res.table["mse"], direct, rtol=1e-10)
    assert len(set(np.round(direct, 12))) == 3  # the values differ: a sweep ignoring c must fail here


def test_an_infinite_actuator_limit_means_none_and_reaches_the_run():
    # `hysfuzz sweep --u-max inf` sends u_max = inf to every run: allowed (inf means "no bound"), and the run is the
    # unbounded one, not the example's default bound of 10
    import math

    import hysfuzz as h

    sc = h.examples.get("example2", u_max=math.inf)
    ref = h.simulate(sc, "abc", mode="sampled", T=0.2)
    got = SW.sweep("example2", {"u_max": [math.inf]}, controller="abc", mode="sampled", T=0.2, progress=False)
    assert got.table["max_abs_u"].iloc[0] == pytest.approx(float(np.max(np.abs(ref.u_cmd))), rel=1e-12)
    assert got.table["max_abs_u"].iloc[0] > 10  # the bound of 10 did not apply
    with pytest.raises(h.ParameterError, match="must be finite"):
        SW.sweep("example2", {"plant.a": [math.inf]}, controller="abc", mode="sampled", T=0.2, progress=False)
