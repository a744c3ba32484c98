"""The compiled sampled loop and the runner cache against the CasADi virtual machine."""

from __future__ import annotations

import numpy as np
import pytest

import hysfuzz as h
from hysfuzz import ParameterError
from hysfuzz.simulation import compiled as _compiled
from hysfuzz.simulation import compiled_loop_setting, use_compiled_loop
from hysfuzz.simulation import run as S

needs_cc = pytest.mark.skipif(_compiled.compiler() is None, reason="no C compiler")


def _short(**kw):
    return h.examples.example1(**kw).replace(T=2.0)


@needs_cc
def test_compiled_equals_vm():
    sc = _short()
    with use_compiled_loop(None):
        rc = h.simulate(sc, mode="sampled")
    with use_compiled_loop(False):
        rv = h.simulate(sc, mode="sampled")
    for k in ("x", "z", "u", "u_cmd", "s", "omega", "r"):
        np.testing.assert_allclose(getattr(rc, k), getattr(rv, k), rtol=0, atol=1e-12, err_msg=k)
    for k in rv.diagnostics:
        np.testing.assert_allclose(rc.diagnostics[k], rv.diagnostics[k], rtol=1e-12, atol=1e-12, err_msg=k)


@needs_cc
def test_compiled_loop_accumulators_match_the_trajectory():
    sc = _short(seed=3)
    ctrl = sc.controller("iafc")
    runner = S._runner(S._Sampled, sc, ctrl, {"dt": 1e-3, "substeps": 4})
    loop = runner.compiled()
    X0 = np.concatenate([sc.x0, sc.initial_hysteresis_state(), [sc.u0], ctrl.initial_state(),
                         runner.initial_aux(sc.u0)])
    assert X0.size == loop.nX
    t = 1e-3 * np.arange(2001)
    X, Y, _ = loop.run(X0, t)
    Xf, none, acc = loop.run(X0, t, store=False, t_after=1.0)
    assert none is None
    np.testing.assert_array_equal(Xf, X[-1])
    e = Y[:, 3] - X[:, 0]
    np.testing.assert_allclose(acc[0], np.sum(e**2), rtol=1e-12)
    np.testing.assert_allclose(acc[1], np.sum(e[t >= 1.0 - 1e-12] ** 2), rtol=1e-12)
    assert acc[2] == np.count_nonzero(t >= 1.0 - 1e-12)
    assert acc[3] == np.max(np.abs(e)) and acc[4] == np.max(np.abs(Y[:, 0]))
    assert acc[5] == np.max(np.abs(X)) and acc[6] == -1
    d0 = runner.diagnostics_from  # min / max kept for the diagnostics only (what the sweeps' failure rules read)
    assert loop.track_from == d0 == 4 + sc.plant.n and len(runner.diagnostic_names) == loop.ny - d0
    np.testing.assert_array_equal(acc[7::2][d0:], Y.min(axis=0)[d0:])
    np.testing.assert_array_equal(acc[8::2][d0:], Y.max(axis=0)[d0:])
    assert np.all(np.isnan(acc[7 : 7 + 2 * d0]))  # the others: NaN (not tracked), never a stale number
    _, _, stored = loop.run(X0, t, t_after=1.0)
    assert np.all(np.isnan(stored[7:]))  # a stored trajectory carries its own min / max


def _nan_io():
    """A synthetic io (X, t, p) -> (X_next, y): one state, y = [u, s, w, y_m, y_m', d1, d2] with the diagnostic
    d1 = sqrt(t - 0.5) (NaN before t = 0.5) and d2 = sqrt(0.5 - t) (NaN after), both finite states."""
    import casadi as ca

    X, t, p = ca.SX.sym("X", 1), ca.SX.sym("t"), ca.SX.sym("p", 0)
    y = ca.vertcat(X[0], 0, 0, ca.sin(t), ca.cos(t), ca.sqrt(t - 0.5), ca.sqrt(0.5 - t))
    return ca.Function("nan_io", [X, t, p], [X * 0.5, y], ["X", "t", "p"], ["X_next", "y"])


@needs_cc
@pytest.mark.parametrize("d0", [0, 5, 7])
def test_compiled_loop_min_max_report_a_nan_of_any_sample(d0):
    # the branch-free min / max remember a NaN apart: a NaN at the start or at the end of the run wins
    io = _nan_io()
    loop = _compiled.compile_loop(io, track_from=d0)
    t = np.linspace(0.0, 1.0, 101)
    X, Y, _ = loop.run(np.array([1.0]), t)
    _, _, acc = loop.run(np.array([1.0]), t, store=False)
    lo, hi = acc[7::2], acc[8::2]
    for i in range(7):
        if i < d0 or i >= 5:
            assert np.isnan(lo[i]) and np.isnan(hi[i]), i
        else:
            assert lo[i] == Y[:, i].min() and hi[i] == Y[:, i].max(), i
    assert np.all(np.isnan(Y[:50, 5])) and np.all(np.isfinite(Y[51:, 5]))  # the NaNs are really there


def test_track_from_is_checked():
    with pytest.raises(ValueError, match=r"track_from must be an integer in \[0, 7\]"):
        _compiled.source(_nan_io(), track_from=8)


@needs_cc
def test_compiled_loop_locates_the_first_non_finite_sample():
    # theta_g(0) = 1e-200: g-hat ~ 1e-200, the IAFC's command overflows and the state is non-finite from k = 1
    sc = _short().replace(u_max=float("inf"))  # the saturation would keep the command finite
    ctrl = sc.controller("iafc")
    runner = S._runner(S._Sampled, sc, ctrl, {"dt": 1e-3, "substeps": 4})
    loop = runner.compiled()
    z0 = ctrl.initial_state()
    z0[ctrl.blocks["theta_f"]:] = 1e-200
    X0 = np.concatenate([sc.x0, sc.initial_hysteresis_state(), [sc.u0], z0, runner.initial_aux(sc.u0)])
    t = 1e-3 * np.arange(201)
    X, _, acc = loop.run(X0, t)
    bad = ~np.all(np.isfinite(X), axis=1)
    first = int(np.argmax(bad))
    assert bad.any() and first >= 1 and np.all(np.isfinite(X[:first]))
    assert acc[6] == first
    assert np.isnan(acc[5]) == np.isnan(np.max(np.abs(X))) and not np.isfinite(acc[5])
    _, _, acc2 = loop.run(X0, t, store=False)
    assert acc2[6] == first and not np.isfinite(acc2[5])
    # and a finite run: the maximum magnitude over every state, bit for bit
    X, _, acc = loop.run(np.concatenate([sc.x0, sc.initial_hysteresis_state(), [sc.u0], ctrl.initial_state(),
                                         runner.initial_aux(sc.u0)]), t)
    assert acc[5] == np.max(np.abs(X)) and acc[6] == -1


def test_runner_cache_reuses_and_separates():
    sc = _short()
    ctrl = sc.controller("iafc")
    st = {"dt": 1e-3, "substeps": 4}
    r1 = S._runner(S._Sampled, sc, ctrl, st)
    assert S._runner(S._Sampled, sc, ctrl, dict(st)) is r1
    assert S._runner(S._Sampled, sc, ctrl, {"dt": 1e-3, "substeps": 2}) is not r1
    c2 = ctrl.replace(gamma1=20.0)
    assert S._runner(S._Sampled, sc, c2, st) is not r1
    # a changed controller gives the result of a fresh build (no stale cache)
    a = h.simulate(sc, c2, mode="sampled").mse()
    S.clear_cache()
    b = h.simulate(sc, c2, mode="sampled").mse()
    assert a == b


def test_vm_fallback_without_compiler(monkeypatch):
    monkeypatch.setattr(_compiled, "compiler", lambda: None)
    monkeypatch.setattr(_compiled, "_LOADED", {})
    S.clear_cache()
    sc = _short()
    res = h.simulate(sc, mode="sampled")
    runner = S._runner(S._Sampled, sc, sc.controller("iafc"), {"dt": 1e-3, "substeps": 4})
    assert runner.compiled() is None
    # example 1 over 2 s: the same numbers as the compiled path (or the VM, when it is the only one)
    S.clear_cache()
    monkeypatch.undo()
    assert h.simulate(sc, mode="sampled").mse() == pytest.approx(res.mse(), rel=1e-12)


def test_use_compiled_loop_sets_restores_and_checks_its_flag():
    before = compiled_loop_setting()
    with use_compiled_loop(False):
        assert compiled_loop_setting() is False
        runner = S._runner(S._Sampled, _short(), _short().controller("iafc"), {"dt": 1e-3, "substeps": 4})
        assert runner.compiled() is None  # the virtual machine
    assert compiled_loop_setting() is before
    use_compiled_loop(True)  # a plain call sets it for good
    try:
        assert compiled_loop_setting() is True
    finally:
        use_compiled_loop(before)
    with pytest.raises(ParameterError, match="flag must be True, False or None"):
        use_compiled_loop("no")
    assert compiled_loop_setting() is before
