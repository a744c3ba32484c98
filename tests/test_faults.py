"""Faults during simulation (#8): each stops with a SimulationError carrying the time, the state and a hint, and
the part computed before the fault is kept (``err.partial``, or the return value with raise_on_failure=False).
Also the robust modifications of the adaptive laws: projection, sigma-modification, dead zone."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz.errors import SimulationError

SC = h.examples.example1()
CTRL = SC.controller("iafc")
PLANT = SC.plant
# e-modification with nu = 1 leaks theta_g towards 0 while |e^T P b| is large at the start: g-hat crosses 0
# within 0.4 s, a cheap, deterministic way to meet the g-hat -> 0 fault without projection
GHAT_TO_ZERO = CTRL.replace(modification=h.Modification(e_mod=1.0))


def _wrong_sign_plant() -> h.Plant:
    # g -> -g breaks Assumption 1 (g > 0): the loop pushes the wrong way and diverges
    return h.Plant(2, F=lambda x, t: PLANT.F(x, t), g=lambda x, t: -PLANT.g(x, t), hysteresis=PLANT.hysteresis)


def _check_error(err: SimulationError, mode: str):
    msg = str(err)
    assert f"at t = {err.time:.6g} s" in msg
    for name in ("x1", "x2", "h_omega", "u", "theta_f", "theta_g", "g_hat"):
        assert name in err.state and f"{name}=" in msg
    assert err.hint and "hint: " + err.hint in msg
    p = err.partial
    assert isinstance(p, h.SimulationResult) and p.status == "failed" and p.message == msg
    assert p.mode == mode and p.t.size >= 1
    assert p.t[-1] < err.time + 1e-12
    # the state in the error is the last sample kept
    np.testing.assert_array_equal(err.state["x1"], p.x[-1, 0])
    np.testing.assert_array_equal(err.state["theta_g"], p.theta_g[-1])
    for arr in (p.x, p.u, p.omega, p.z, p.r):
        assert arr.shape[0] == p.t.size and np.all(np.isfinite(arr))


def test_ghat_to_zero_sampled_partial_is_the_prefix_of_the_run():
    with pytest.raises(SimulationError) as info:
        h.simulate(SC, GHAT_TO_ZERO, mode="sampled", T=1.0)
    err = info.value
    _check_error(err, "sampled")
    assert "the controller failed" in str(err) and "g-hat fell to 1e-06 or below" in err.hint
    assert "Projection" in err.hint
    assert err.state["g_hat"] <= 1e-6  # g-hat at the failure time
    p = err.partial
    assert np.all(p.diagnostics["g_hat"] > 1e-6)  # ... and above the limit at every sample kept
    # the partial result is exactly the run up to the last good sample (same grid, same sampled recursion)
    ok = h.simulate(SC, GHAT_TO_ZERO, mode="sampled", T=round(p.t[-1], 9))
    np.testing.assert_array_equal(ok.x, p.x)
    np.testing.assert_array_equal(ok.z, p.z)
    np.testing.assert_array_equal(ok.u, p.u)
    # without raising: the same partial result comes back
    r = h.simulate(SC, GHAT_TO_ZERO, mode="sampled", T=1.0, raise_on_failure=False)
    assert r.status == "failed" and r.message == str(err)
    np.testing.assert_array_equal(r.z, p.z)


@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_projection_prevents_the_ghat_fault(mode):
    eps = 0.1
    ctrl = GHAT_TO_ZERO.replace(projection=h.Projection(eps=eps))
    r = h.simulate(SC, ctrl, mode=mode, T=1.0)
    assert r.status == "ok"
    # Wang's element-wise floor: theta_g,i >= eps (sampled: exactly, by the discrete projection after each step)
    slack = 1e-6 if mode == "continuous" else 0.0
    assert r.theta_g.min() >= eps - slack
    # so g-hat = theta_g^T eta >= eps (to rounding), eta being non-negative and summing to one
    assert r.diagnostics["g_hat"].min() >= eps - slack - 1e-12


def test_ghat_fault_continuous_keeps_what_was_computed():
    # CVODES stalls where g-hat reaches 0 (the law (20) is singular there); the chunk is redone step by step so
    # that the result up to the stall is kept, and the state shows g-hat near 0
    r = h.simulate(SC, GHAT_TO_ZERO, mode="continuous", T=1.0, max_num_steps=5000, raise_on_failure=False)
    assert r.status == "failed"
    assert 0.1 < r.t[-1] < 0.4  # not lost with the 1-s chunk: the sampled mode meets the same fault at 0.385 s
    assert abs(r.diagnostics["g_hat"][-1]) < 0.05 < r.diagnostics["g_hat"][0]


def test_cvodes_failure_raises_with_hint():
    with pytest.raises(SimulationError) as info:
        h.simulate(SC, mode="continuous", T=0.1, max_num_steps=1)
    err = info.value
    _check_error(err, "continuous")
    assert "the integrator failed" in str(err)
    assert "CV_TOO_MUCH_WORK" in err.hint and "raise max_num_steps" in err.hint
    assert err.time == pytest.approx(1e-3) and err.partial.t.size == 1
    np.testing.assert_array_equal(err.partial.x[0], SC.x0)


def test_blow_up_is_located_and_partial_kept():
    # with projection g-hat stays >= eps, so the wrong-signed loop runs until the state leaves state_bound
    # Assumption 1 broken on purpose; a bound would keep the loop finite
    sc = SC.replace(plant=_wrong_sign_plant(), u_max=float("inf"), check_gain_sign=False)
    ctrl = CTRL.replace(projection=h.Projection(eps=0.1))
    bound = 1e3
    with pytest.raises(SimulationError) as info:
        h.simulate(sc, ctrl, mode="sampled", T=20.0, state_bound=bound)
    err = info.value
    _check_error(err, "sampled")
    assert "non-finite or exceeded state_bound" in str(err) and "diverged" in err.hint
    p = err.partial
    # every state sample kept is within the bound (the recorded u and omega are those applied over the next
    # sample period, so they are not states of the kept samples) and the run stopped early
    assert np.abs(p.x).max() <= bound and np.abs(p.z).max() <= bound
    assert err.time < 20.0
    # the first sample not kept is outside it: rerun up to it without the bound and look
    nxt = h.simulate(sc, ctrl, mode="sampled", T=round(err.time, 9), state_bound=1e300, raise_on_failure=False)
    Xn = np.concatenate([nxt.x[-1], nxt.z[-1], [nxt.u[-2], nxt.omega[-2]]])
    assert not (np.all(np.isfinite(Xn)) and np.abs(Xn).max() <= bound)


def test_raise_on_failure_false_returns_partial():
    r = h.simulate(SC, mode="continuous", T=0.1, max_num_steps=1, raise_on_failure=False)
    assert r.status == "failed" and "the integrator failed" in r.message
    assert r.summary()["status"] == "failed"


# -- the robust modifications, against independent transcriptions -------------------------------------------
def _rates(ctrl, x, z, r, s):
    return np.asarray(ctrl.rate_function(x, z, r, s)).ravel()


def _plain_parts(x, z, r, s):
    """Independent numpy transcription of (26)-(27) for example 1's IAFC."""
    c, d, beta = CTRL.c, CTRL.d, CTRL.beta
    xi, eta = CTRL.basis_f(x), CTRL.basis_g(x)
    tf, tg = z[:25], z[25:]
    e = r[:2] - x
    p = e @ CTRL.P[:, -1]
    u_iafc = (-(tf @ xi) + r[2] + CTRL.k[1] * e[0] + CTRL.k[0] * e[1]) / (c * (tg @ eta)) + s * d / c
    v = c * u_iafc + c * beta * r[0] - s * d
    return p, -CTRL.gamma1 * p * xi, -CTRL.gamma2 * p * eta * v, tf, tg


POINTS = [
    (np.array([0.3, -0.2]), np.array([0.1, 0.5, -0.3]), 1.0),
    (np.array([-1.0, 2.0]), np.array([0.4, -1.0, 2.0]), -1.0),
    (np.array([0.01, 0.0]), np.array([0.0, 0.0, 0.0]), 0.0),
]


@pytest.mark.parametrize("i", range(len(POINTS)))
def test_rates_plain_sigma_emod_deadzone(i):
    x, r, s = POINTS[i]
    rng = np.random.default_rng(i)
    z = np.concatenate([rng.normal(size=25), rng.uniform(0.2, 1.0, 9)])
    p, rf, rg, tf, tg = _plain_parts(x, z, r, s)
    np.testing.assert_allclose(_rates(CTRL, x, z, r, s), np.concatenate([rf, rg]), rtol=1e-10, atol=1e-12)
    sig, nu = 0.3, 0.7
    m = CTRL.replace(modification=h.Modification(sigma=sig, e_mod=nu))
    leak = sig + nu * abs(p)
    want = np.concatenate([rf - CTRL.gamma1 * leak * tf, rg - CTRL.gamma2 * leak * tg])
    np.testing.assert_allclose(_rates(m, x, z, r, s), want, rtol=1e-10, atol=1e-12)
    for dz in (abs(p) / 2, abs(p) * 2 + 1e-9):
        m = CTRL.replace(modification=h.Modification(dead_zone=dz))
        want = np.concatenate([rf, rg]) if abs(p) >= dz else np.zeros(34)
        np.testing.assert_allclose(_rates(m, x, z, r, s), want, rtol=1e-10, atol=1e-12)


def test_projection_rules():
    x, r, s = POINTS[0]
    rng = np.random.default_rng(7)
    tf = rng.normal(size=25)
    tg = rng.uniform(0.2, 1.0, 9)
    tg[[0, 4]] = 0.05  # on the floor eps
    z = np.concatenate([tf, tg])
    p, rf, rg, _, _ = _plain_parts(x, z, r, s)
    eps = 0.05
    # element-wise floor: a rate that would push theta_g,i below eps is 0; the others are untouched
    pr = CTRL.replace(projection=h.Projection(eps=eps))
    got = _rates(pr, x, z, r, s)
    want_g = np.where((tg <= eps) & (rg < 0), 0.0, rg)
    np.testing.assert_allclose(got, np.concatenate([rf, want_g]), rtol=1e-10, atol=1e-12)
    # norm rule on the ball |theta_f| = M_f: the outward radial part is removed, so d|theta_f|^2/dt = 0
    M_f = float(np.linalg.norm(tf))
    pr = CTRL.replace(projection=h.Projection(eps=eps, M_f=M_f * (1 - 1e-12)))
    got_f = _rates(pr, x, z, r, s)[:25]
    if tf @ rf > 0:
        np.testing.assert_allclose(got_f, rf - tf * (tf @ rf) / (tf @ tf), rtol=1e-9, atol=1e-12)
        assert abs(tf @ got_f) < 1e-9 * np.linalg.norm(rf) * M_f
    else:  # an inward rate is left alone
        np.testing.assert_allclose(got_f, rf, rtol=1e-10, atol=1e-12)
    # with the opposite error the rate flips: exactly one of the two cases is outward, test both
    x2 = 2 * r[:2] - x
    p2, rf2, _, _, _ = _plain_parts(x2, z, r, s)
    got_f2 = _rates(pr, x2, z, r, s)[:25]
    if tf @ rf2 > 0:
        np.testing.assert_allclose(got_f2, rf2 - tf * (tf @ rf2) / (tf @ tf), rtol=1e-9, atol=1e-12)
    else:
        np.testing.assert_allclose(got_f2, rf2, rtol=1e-10, atol=1e-12)
    assert (tf @ rf > 0) != (tf @ rf2 > 0)


def test_nan_reference_is_caught():
    # a reference that turns NaN at t = 0.05: the states become NaN and the run stops with the blow-up error
    # instead of returning NaNs silently
    sc = SC.replace(reference=h.Reference(lambda t: 0.5 * ca.sin(2.3 * t) + ca.if_else(t < 0.05, 0, np.nan)))
    r = h.simulate(sc, mode="sampled", T=0.2, raise_on_failure=False)
    assert r.status == "failed" and "non-finite" in r.message
    assert r.t[-1] <= 0.05 + 1e-12


@pytest.mark.parametrize("case", ["too_much_work", "ghat_stall", "wrong_sign"])
def test_a_failing_continuous_run_prints_nothing_but_raises_the_error(case, capfd):
    """CVODES printed its own lines ("mxstep steps taken before reaching tout", a "t + h = t" warning per step,
    ~40 lines for the g-hat stall) on the C-level stderr before the one-line error (#23): now nothing at all,
    and the error still says when, in which state, and the CVODES flag."""
    sc, ctrl, kw = {
        "too_much_work": (SC, "iafc", dict(T=0.1, max_num_steps=1)),
        "ghat_stall": (SC, GHAT_TO_ZERO, dict(T=1.0, max_num_steps=5000)),
        "wrong_sign": (SC.replace(plant=_wrong_sign_plant(), check_gain_sign=False), "iafc", dict(T=5.0)),
    }[case]
    capfd.readouterr()
    with pytest.raises(SimulationError, match="the integrator failed") as info:
        h.simulate(sc, ctrl, mode="continuous", **kw)
    out, err = capfd.readouterr()
    assert out == "" and err == "", (out[:500], err[:500])
    e = info.value
    _check_error(e, "continuous")
    assert 'CVode returned "CV_TOO_MUCH_WORK"' in e.hint and f"and {e.time:g} s" in e.hint
