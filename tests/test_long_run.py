"""Long runs (#8): parameter drift of the plain adaptive laws under a bounded disturbance, the robust
modifications that stop it, and example 1 over 600 s in both modes.

The drift tests (a few seconds, sampled mode, Ts = 5 ms) and the 600-s runs (about 25 s together since the
sampled loop is compiled and the continuous mode records its signals chunk by chunk) all run by default, in CI;
the 600-s runs are marked ``slow`` so ``-m "not slow"`` leaves them out of a quick local run
(docs/failure-modes.md records their measured results).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz.errors import SimulationError

SC = h.examples.example1()
CTRL = SC.controller("iafc")
PROJ = h.Projection(eps=0.1, M_g=4.0, M_f=15.0)
SAMPLED = dict(mode="sampled", dt=5e-3)
ETA0 = CTRL.basis_g(np.zeros(2))  # eta(0): g-hat at the set-point x = 0 is theta_g^T eta(0)
DEAD_ZONE = 0.2


def _disturbed(amplitude: float = 1.0, regulation: bool = False) -> h.Scenario:
    """Example 1 with d(t) = amplitude sin(7 t) added to the plant's last equation (the channel of (37)).

    ``regulation``: the set-point y_m = 0 from rest, x(0) = [0, 0], instead of the paper's tracking task.
    """
    p = SC.plant
    plant = h.Plant(2, F=lambda x, t: p.F(x, t), g=lambda x, t: p.g(x, t), hysteresis=p.hysteresis,
                    disturbance=lambda x, t: amplitude * ca.sin(7.0 * t), name="example1_disturbed")
    if not regulation:
        return SC.replace(plant=plant, name="example1_disturbed")
    return SC.replace(plant=plant, name="example1_regulation", reference=h.Reference(lambda t: 0 * t, name="0"),
                      x0=[0.0, 0.0])


def _window_means(r, v, width):
    edges = np.arange(0.0, r.t[-1] - width + 1e-9, width)
    return np.array([v[(r.t >= a) & (r.t < a + width)].mean() for a in edges])


def _sigma_bound_holds(r, sigma):
    """The sigma-modification's bound on the sampled (Euler) laws, derived in the test below."""
    c = CTRL
    p = r.diagnostics["ePb"]
    v = c.c * r.diagnostics["u_iafc"] + c.c * c.beta * r.y_ref - r.s * c.d  # the multiplier of (27)
    ng, nf = np.linalg.norm(r.theta_g, axis=1), np.linalg.norm(r.theta_f, axis=1)
    return (ng.max() <= max(ng[0], np.abs(p * v).max() / sigma) * (1 + 1e-12)
            and nf.max() <= max(nf[0], np.abs(p).max() / sigma) * (1 + 1e-12))


@pytest.fixture(scope="module")
def regulation_runs():
    """y_m = 0 under d(t) = 2 sin(7 t): the plain law, a dead zone, sigma-modification."""
    sc = _disturbed(2.0, regulation=True)
    kw = dict(SAMPLED, raise_on_failure=False)
    plain = h.simulate(sc, CTRL, T=200.0, **kw)
    dead = h.simulate(sc, CTRL.replace(modification=h.Modification(dead_zone=DEAD_ZONE)), T=300.0, **kw)
    leaky = h.simulate(sc, CTRL.replace(modification=h.Modification(sigma=0.01)), T=200.0, **kw)
    return plain, dead, leaky


def test_plain_law_drifts_in_regulation(regulation_runs):
    plain, _, _ = regulation_runs
    # Mechanism (derivation, docs/failure-modes.md): with y_m = 0, (27) reads theta_g' = -gamma2 p eta (k^T e - f_hat)
    # / g_hat, and p k^T e = (25 e + 5 e')(e + 10 e') = 25 e^2 + 255 e e' + 50 e'^2, whose time average is
    # 25 <e^2> + 50 <e'^2> > 0 (<e e'> = <(e^2/2)'> -> 0): any residual error pushes theta_g down along eta(0).
    e = plain.error_vector
    q = plain.diagnostics["ePb"] * (e[:, 0] + 10.0 * e[:, 1])  # p k^T e, k^T e transcribed from k = [10, 1]
    assert np.all(_window_means(plain, q, 20.0) > 0)
    # and so g-hat at the set-point falls in every 20-s window, steadily, until the g-hat fault
    g0 = plain.theta_g @ ETA0
    means = _window_means(plain, g0, 20.0)
    assert np.all(np.diff(means) < 0), means
    assert plain.status == "failed" and "g-hat" in plain.message
    assert 60.0 < plain.t[-1] < 180.0  # measured 116.2 s (288 s without the disturbance, 198 s with amplitude 1)
    assert plain.theta_g[-1] @ ETA0 < 0.2 * means[0]  # not a start-up fault: g-hat(0) had fallen from ~0.5


def test_dead_zone_stops_the_drift(regulation_runs):
    _, dead, _ = regulation_runs
    assert dead.status == "ok" and dead.t[-1] == pytest.approx(300.0)
    p = dead.diagnostics["ePb"]
    # the dead zone's rule, exactly (sampled Euler: z_{k+1} = z_k + Ts * 0): no change while |p_k| < delta
    quiet = np.abs(p[:-1]) < DEAD_ZONE
    assert quiet.mean() > 0.9
    assert np.array_equal(dead.z[1:][quiet], dead.z[:-1][quiet])
    # after the transient |p| never reaches delta again, so the parameters are constant: bounded, no drift
    late = dead.t >= 150.0
    assert np.abs(p[late]).max() < DEAD_ZONE  # measured 0.18
    assert np.array_equal(dead.z[late], np.broadcast_to(dead.z[late][0], dead.z[late].shape))
    g0 = dead.theta_g @ ETA0
    assert g0.min() > 0.15  # measured 0.223, where the plain law went on to the fault (g-hat <= 1e-6)
    # the price: a larger residual error, |25 e + 5 e'| < delta (measured MSE 5.3e-6 after 150 s)
    assert dead.mse(after=150.0) < 2e-5


def test_sigma_modification_bounds_but_leaks_g_hat_in_regulation(regulation_runs):
    plain, _, leaky = regulation_runs
    # sigma-modification bounds the parameters (the bound below holds up to the fault) but leaks theta_g
    # towards 0, the direction the drift already goes: g-hat fails sooner (measured 66.8 s against 116.2 s)
    assert _sigma_bound_holds(leaky, 0.01)
    assert leaky.status == "failed" and "g-hat" in leaky.message
    assert leaky.t[-1] < plain.t[-1]


def test_sigma_towards_the_initial_parameters_stops_the_drift():
    """Leakage towards theta(0) instead of 0 (Modification(toward="initial")) bounds the drift without the fault.

    Derivation (sampled, Euler): theta+ - theta0 = (1 - Ts gamma sigma)(theta - theta0) - Ts gamma p eta v with
    |eta| <= 1, so |theta_k - theta0| <= max_j |p_j v_j| / sigma for every k (theta_f: v = 1).
    """
    sigma = 0.01
    sc = _disturbed(2.0, regulation=True)
    ctrl = CTRL.replace(modification=h.Modification(sigma=sigma, toward="initial"))
    r = h.simulate(sc, ctrl, T=300.0, **SAMPLED)  # the plain law fails by g-hat at 116 s in this set-up
    assert r.status == "ok"
    c = CTRL
    p = r.diagnostics["ePb"]
    v = c.c * r.diagnostics["u_iafc"] + c.c * c.beta * r.y_ref - r.s * c.d
    dg = np.linalg.norm(r.theta_g - c.theta_g0, axis=1)
    df = np.linalg.norm(r.theta_f - c.theta_f0, axis=1)
    assert dg.max() <= np.abs(p * v).max() / sigma * (1 + 1e-12)
    assert df.max() <= np.abs(p).max() / sigma * (1 + 1e-12)
    g0 = r.theta_g @ ETA0
    assert g0.min() > 0.25  # measured 0.314 (it starts at 0.62); the plain law fell to the fault
    means = _window_means(r, g0, 50.0)
    assert abs(means[-1] - means[-2]) < 0.01  # levelled off (measured 0.316 at 300 s)


@pytest.fixture(scope="module")
def tracking_runs():
    sc = _disturbed(1.0)
    kw = dict(SAMPLED, T=150.0)
    sigma = 0.01
    plain = h.simulate(sc, CTRL, **kw)
    leaky = h.simulate(sc, CTRL.replace(modification=h.Modification(sigma=sigma)), **kw)
    return plain, leaky, sigma


def test_sigma_modification_keeps_parameters_bounded(tracking_runs):
    # the paper's tracking task under d(t) = sin(7 t): here the plain law does not drift (the reference excites
    # the loop; measured |theta_g| window maxima 2.29, 1.80, ... 1.74 over 600 s) and sigma only adds its bound
    plain, leaky, sigma = tracking_runs
    assert leaky.status == "ok"
    # derivation: theta+ = (1 - Ts gamma sigma) theta - Ts gamma p eta v with |eta| <= 1 (non-negative, sums
    # to one) gives |theta_k| <= max(|theta_0|, max_j |p_j v_j| / sigma) for every k; the same for theta_f with v = 1
    assert _sigma_bound_holds(leaky, sigma)
    # at the price of a small bias only: the tracking error stays of the plain law's size
    assert leaky.mse(after=100) < 2 * plain.mse(after=100) + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_example1_600s_with_projection(mode):
    r = h.simulate(SC, CTRL.replace(projection=PROJ), mode=mode, T=600.0)
    assert r.status == "ok" and r.t[-1] == pytest.approx(600.0)
    tol = 1e-6  # continuous: the projection holds up to the integration tolerance; sampled: exactly
    assert np.linalg.norm(r.theta_g, axis=1).max() <= PROJ.M_g + tol
    assert np.linalg.norm(r.theta_f, axis=1).max() <= PROJ.M_f + tol
    assert r.theta_g.min() >= PROJ.eps - tol
    assert r.mse(after=580.0) < SC.paper_mse["iafc"]  # tracking at least as good as the paper's 20-s figure


@pytest.mark.slow
def test_example1_600s_plain_sampled():
    r = h.simulate(SC, CTRL, mode="sampled", T=600.0)
    assert r.status == "ok" and r.diagnostics["g_hat"].min() > 0.1  # measured 0.23
    assert r.mse(after=580.0) < SC.paper_mse["iafc"]


@pytest.mark.slow
def test_example1_plain_continuous_fails_by_ghat_drift():
    # the paper's law without projection, integrated by CVODES: theta_g,1 falls steadily (0.29 at 20 s, -0.38 at
    # 154 s) until g-hat reaches 0 at t ~ 154.4 s, where CVODES stalls (the sampled loop above does not drift so)
    with pytest.raises(SimulationError) as info:
        h.simulate(SC, CTRL, mode="continuous", T=600.0, max_num_steps=20_000)
    err = info.value
    assert 120.0 < err.time < 200.0
    assert abs(err.state["g_hat"]) < 0.05
    g = err.partial.diagnostics["g_hat"]
    assert g[err.partial.t <= 100.0].min() > 0.1  # a slow drift, not a start-up fault (measured 0.21)
    th1 = err.partial.theta_g[:, 0]
    assert th1[np.searchsorted(err.partial.t, 20.0)] > 0 > th1[-1]
    assert err.partial.t[-1] > err.time - 0.01  # kept up to the stall, not lost with its 1-s chunk
