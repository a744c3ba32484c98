"""hysfuzz.sweeps: grids, draws, the compiled fast path against simulate(), failures, resume, executors, Dask."""

from __future__ import annotations

import logging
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


def test_interrupted_sweep_resumes_from_the_file(tmp_path, monkeypatch):
    out = tmp_path / "sweep.csv"
    params = {"plant.a": [0.5, 0.75, 1.0, 1.25, 1.5]}
    full = SW.sweep("example1", params, out=out, T=T, progress=False, chunk_size=2)
    lines = out.read_text().splitlines(keepends=True)
    assert len(lines) == 6
    # an interruption: two rows kept and half of a third
    out.write_text("".join(lines[:3]) + lines[3][:10])
    calls = []
    real = runner._one
    monkeypatch.setattr(runner, "_one", lambda spec, i, p: calls.append(i) or real(spec, i, p))
    again = SW.sweep("example1", params, out=out, T=T, progress=False)
    done_before = {int(ln.split(",")[0]) for ln in lines[1:3]}
    assert sorted(calls) == sorted(set(range(5)) - done_before)
    np.testing.assert_allclose(again.table["mse"], full.table["mse"], rtol=1e-15)
    assert len(out.read_text().splitlines()) == 6
    # a different sweep in the same file is refused
    with pytest.raises(ParameterError, match="different sweep|other parameter values"):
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


def test_dask_local_cluster_equals_local_run():
    distributed = pytest.importorskip("distributed")
    params = {"plant.a": [0.7, 1.0, 1.3], "seed": [0, 1]}
    local = SW.sweep("example1", params, T=T, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        res = SW.sweep("example1", params, T=T, progress=False, executor=client.get_executor(), chunk_size=2)
    np.testing.assert_allclose(res.table["mse"], local.table["mse"], rtol=1e-13)
    assert (res.table["status"] == "ok").all()
