"""The continuous mode's speed settings (dense LU, compiled rhs/Jacobian/outputs, zero-copy chunks) change no result.

The reference is the same run with the earlier settings: CasADi's sparse QR (``linear_solver="qr"``) and the
virtual machine (``use_compiled_loop(False)``), on a short horizon of example 1 at the default tolerances.
"""

from __future__ import annotations

import numpy as np
import pytest

import hysfuzz as hf
import hysfuzz.simulation as sim
from hysfuzz.simulation import continuous


def _run(monkeypatch, linear_solver: str, compiled: bool | None, **kw):
    monkeypatch.setattr(continuous, "LINEAR_SOLVER", linear_solver)
    sim.clear_cache()
    try:
        with sim.use_compiled_loop(compiled):
            return hf.simulate(hf.examples.example1(), T=2.0, **kw)
    finally:
        sim.clear_cache()


@pytest.fixture(scope="module")
def slow():
    mp = pytest.MonkeyPatch()
    try:
        return _run(mp, "qr", False)
    finally:
        mp.undo()


def test_fast_settings_keep_the_mse_to_6_digits(monkeypatch, slow, tmp_path):
    monkeypatch.setenv("HYSFUZZ_CACHE_DIR", str(tmp_path))
    fast = _run(monkeypatch, "lapacklu", True)  # compiled (jit) even on this short run
    assert list(tmp_path.glob("cvodes_*.casadi")), "the compiled integrator was not built"
    assert f"{fast.mse():.5e}" == f"{slow.mse():.5e}"
    # the trajectories agree to the integrator's tolerance, far below what the MSE's 6 digits need
    assert np.max(np.abs(fast.x[:, 0] - slow.x[:, 0])) < 1e-6
    # the recorded signals come from the same states (zero-copy chunks put each row where it belongs)
    assert np.max(np.abs(fast.u - slow.u)) < 1e-4 * max(1.0, np.max(np.abs(slow.u)))
    # a second process-equivalent build loads the cached file and gives the same numbers bit for bit
    again = _run(monkeypatch, "lapacklu", True)
    assert np.array_equal(again.x, fast.x)


def test_the_6_digit_check_fails_for_a_looser_tolerance(monkeypatch, slow):
    loose = _run(monkeypatch, "lapacklu", False, rtol=1e-3, atol=1e-5)
    assert f"{loose.mse():.5e}" != f"{slow.mse():.5e}"


def test_the_vm_runs_the_dense_solver_to_the_same_mse(monkeypatch, slow):
    vm = _run(monkeypatch, "lapacklu", False)
    assert f"{vm.mse():.5e}" == f"{slow.mse():.5e}"


def test_threads_sharing_a_cached_runner_get_their_own_runs():
    from concurrent.futures import ThreadPoolExecutor

    sc = hf.examples.example1()
    x0s = [[0.3, 0.0], [0.25, 0.0], [0.35, 0.0], [0.3, 0.05]]
    serial = [hf.simulate(sc, T=0.5, x0=x0).x for x0 in x0s]
    with ThreadPoolExecutor(4) as pool:
        parallel = list(pool.map(lambda x0: hf.simulate(sc, T=0.5, x0=x0).x, x0s))
    for a, b in zip(serial, parallel, strict=True):
        assert np.array_equal(a, b)
    assert not np.array_equal(serial[0], serial[1])  # the runs differ, so a mix-up would show


def test_the_compiled_continuous_mode_writes_nothing_into_the_working_directory(tmp_path, monkeypatch):
    # CasADi's jit writes its temporary C and object files into the working directory unless told otherwise
    import hysfuzz
    from hysfuzz.simulation import use_compiled_loop
    from hysfuzz.simulation.continuous import _options_key

    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("HYSFUZZ_CACHE_DIR", str(tmp_path / "cache"))  # a cache miss: the integrator is compiled
    hysfuzz.simulation.clear_cache()
    with use_compiled_loop(True):
        hysfuzz.simulate(hysfuzz.examples.example1(), "iafc", mode="continuous", T=2.0)  # full chunks: jit
    hysfuzz.simulation.clear_cache()
    assert sorted(p.name for p in work.iterdir()) == []
    assert any((tmp_path / "cache").glob("cvodes_*.casadi"))  # it was compiled (and cached), not skipped
    assert not list((tmp_path / "cache" / "jit").glob("*.c"))  # and its generated sources removed
    # and the disk cache's key does not depend on that per-process folder
    a = {"jit": True, "jit_options": {"flags": ["-O1"], "directory": "/tmp/a/"}}
    b = {"jit": True, "jit_options": {"flags": ["-O1"], "directory": "/tmp/b/"}}
    assert _options_key(a) == _options_key(b) != _options_key({"jit": True, "jit_options": {"flags": ["-O2"]}})


def test_two_models_differing_in_one_constant_get_their_own_compiled_integrators(tmp_path, monkeypatch):
    """The disk cache of compiled integrators is keyed by the model (#23 mutation audit: dropping the model's
    serialisation from the key passed every test). Example 1 with the plant coefficient a = 1 and a = 1.5, one
    cache folder, one process: each compiled run equals its own uncompiled (virtual machine) run, and the two
    differ (so a compiled integrator loaded for the wrong model would show)."""
    from hysfuzz.codegen import find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler: the continuous mode does not compile")
    monkeypatch.setenv("HYSFUZZ_CACHE_DIR", str(tmp_path / "cache"))
    scs = [hf.examples.example1(a=1.0), hf.examples.example1(a=1.5)]
    runs = {}
    for flag in (True, False):
        for i, sc in enumerate(scs):
            sim.clear_cache()
            with sim.use_compiled_loop(flag):
                runs[flag, i] = hf.simulate(sc, "iafc", mode="continuous", T=2.0)  # two full 1-s chunks
    sim.clear_cache()
    for i in range(2):
        np.testing.assert_allclose(runs[True, i].x, runs[False, i].x, rtol=0, atol=1e-6)
        np.testing.assert_allclose(runs[True, i].z, runs[False, i].z, rtol=0, atol=1e-5)
    assert np.max(np.abs(runs[False, 0].x - runs[False, 1].x)) > 1e-4  # 100 times the agreement asked above
    assert len(list((tmp_path / "cache").glob("cvodes_*.casadi"))) == 2  # one compiled integrator per model


# -- chattering (#27): fixed-step RK4 after a chunk of more than CHATTER_STEPS CVODES steps per output step -------
def _needs_compiler():
    from hysfuzz.codegen import find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler: the continuous mode keeps CVODES throughout")


@pytest.fixture(scope="module")
def chatter_ref():
    """Example 2's ABC at u_s = 10 (u bang-bang between the bounds, a ~500 Hz cycle), CVODES throughout: the
    formulation before #27, the reference. 2 s: the first 1-s chunk is CVODES in both runs, the second is where
    the default switches."""
    return hf.simulate(hf.examples.example2(), "abc", T=2.0, integrator="cvodes")


def _chatter(monkeypatch, step: float | None = None, check: float | None = None):
    if step is not None:
        monkeypatch.setattr(continuous, "RK_STEP", step)
    if check is not None:
        monkeypatch.setattr(continuous, "RK_CHECK", check)
    sim.clear_cache()  # the runners keep their compiled fixed-step loops
    try:
        return hf.simulate(hf.examples.example2(), "abc", T=2.0)
    finally:
        sim.clear_cache()


def _agrees(res, ref) -> bool:
    """The fixed-step chunk against CVODES: the MSE (34) of the chunk to 3 digits (measured: 3e-5 relative) and
    the output within 1e-6 (measured 4e-8; both runs start the chunk from the same CVODES state)."""
    return (abs(res.mse(after=1.0) / ref.mse(after=1.0) - 1) < 1e-3
            and float(np.max(np.abs(res.y - ref.y))) < 1e-6)


def test_a_chattering_run_switches_to_fixed_step_with_the_same_mse(monkeypatch, chatter_ref):
    _needs_compiler()
    fast = _chatter(monkeypatch)
    assert chatter_ref.settings["fixed_step_from"] is None
    assert fast.settings["fixed_step_from"] == 1.0  # it did switch, after the first chunk
    np.testing.assert_array_equal(fast.x[:1001], chatter_ref.x[:1001])  # the first chunk: CVODES in both
    assert _agrees(fast, chatter_ref)
    assert f"{fast.mse():.5e}" == f"{chatter_ref.mse():.5e}"
    # the same chattering: reversals of u within 0.5 %
    from hysfuzz.reproduction.metrics import reversals

    assert abs(reversals(fast.u) / reversals(chatter_ref.u) - 1) < 5e-3


def test_the_comparison_fails_for_a_coarse_unchecked_fixed_step(monkeypatch, chatter_ref):
    _needs_compiler()
    coarse = _chatter(monkeypatch, step=1e-4, check=float("inf"))  # 5 times the step, its check switched off
    assert coarse.settings["fixed_step_from"] == 1.0
    assert not _agrees(coarse, chatter_ref)


def test_a_fixed_step_chunk_failing_its_check_is_redone_by_cvodes(monkeypatch, chatter_ref):
    _needs_compiler()
    # the same coarse step with a check it cannot pass: the chunk and the rest run with CVODES, as the reference
    res = _chatter(monkeypatch, step=1e-4, check=1e-7)
    assert res.settings["fixed_step_from"] is None
    np.testing.assert_array_equal(res.x, chatter_ref.x)


def test_a_run_that_does_not_chatter_is_cvodes_bit_for_bit():
    sc = hf.examples.example1()
    auto = hf.simulate(sc, T=2.0)
    ref = hf.simulate(sc, T=2.0, integrator="cvodes")
    assert auto.settings["fixed_step_from"] is None
    assert np.array_equal(auto.x, ref.x)


def test_tighter_tolerances_than_the_default_keep_cvodes():
    _needs_compiler()
    res = hf.simulate(hf.examples.example2(), "abc", T=1.1, rtol=5e-9, atol=5e-11)
    assert res.settings["fixed_step_from"] is None


@pytest.mark.parametrize("bad", ["rk4", "", None, 1])
def test_integrator_is_checked(bad):
    with pytest.raises(hf.ParameterError, match="integrator must be one of"):
        hf.simulate(hf.examples.example1(), T=0.1, integrator=bad)
