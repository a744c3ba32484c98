"""The adaptive backstepping controller (ABC), a reconstruction of Zhou, Wen and Zhang (2004) (#4 item 1).

The laws are checked against hand derivations written out here in numpy (n = 2 and n = 3), the recursion for
any n against the closed-loop error dynamics it is built to produce (by finite differences), the examples
against the paper's Table 1 and Table 4, and the Lyapunov function of the class along a simulated run.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz import AdaptiveBackstepping, ParameterError
from hysfuzz.examples import PAPER_HYSTERESIS


def phi2(x):
    return ca.vertcat(ca.sin(x[0]), x[0] * x[1])


def phi2_np(x):
    return np.array([np.sin(x[0]), x[0] * x[1]])


def _eval(ctrl, x, z, r):
    u = float(ctrl.law_function(x, z, r, 0.0))
    zdot = np.asarray(ctrl.rate_function(x, z, r, 0.0)).ravel()
    return u, zdot


def _random_point(rng, n, p):
    x = rng.uniform(-2, 2, n)
    z = np.concatenate([rng.uniform(-2, 2, p), rng.uniform(0.05, 2, 1), rng.uniform(0, 2, 1)])
    r = rng.uniform(-2, 2, n + 1)
    return x, z, r


# -- (a) n = 2 against an independent hand derivation --------------------------------------------------------
@pytest.mark.parametrize("robust", ["sign", "tanh"])
def test_n2_matches_hand_derivation(robust):
    c1, c2, gamma, Gamma, eta, eps = 3.0, 7.0, 0.4, 0.9, 1.3, 0.2
    ctrl = AdaptiveBackstepping(2, phi2, [c1, c2], gamma=gamma, Gamma=Gamma, eta=eta, robust=robust,
                                robust_eps=eps)
    rng = np.random.default_rng(1)
    for _ in range(100):
        x, z, r = _random_point(rng, 2, 2)
        theta, rho, D = z[:2], z[2], z[3]
        yr, yr1, yr2 = r
        # hand derivation: z1 = x1 - yr, alpha1 = -c1 z1, z2 = x2 - yr' - alpha1,
        # d alpha1/d x1 = -c1, d alpha1/d yr = c1
        z1 = x[0] - yr
        alpha1 = -c1 * z1
        z2 = x[1] - yr1 - alpha1
        sig = np.sign(z2) if robust == "sign" else np.tanh(z2 / eps)
        ph = phi2_np(x)
        abar2 = -c2 * z2 - z1 - theta @ ph + yr2 + (-c1) * x[1] + c1 * yr1 - D * sig
        u_hand = rho * abar2
        rate_hand = np.concatenate([Gamma * ph * z2, [-gamma * abar2 * z2], [eta * abs(z2)]])
        u, zdot = _eval(ctrl, x, z, r)
        np.testing.assert_allclose(u, u_hand, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(zdot, rate_hand, rtol=1e-12, atol=1e-12)
        d = np.asarray(ctrl.diagnostics_function(x, z, r, 0.0)).ravel()
        np.testing.assert_allclose(d[:3], [z1, z2, abar2], rtol=1e-12, atol=1e-12)


# -- (b) n = 3 against a hand derivation, any n against the error dynamics ------------------------------------
def test_n3_matches_hand_derivation():
    c1, c2, c3, gamma, Gamma, eta, eps = 2.0, 3.0, 5.0, 0.5, 0.5, 0.5, 0.1

    def phi3(x):
        return ca.vertcat(x[0] * x[2], ca.cos(x[1]))

    ctrl = AdaptiveBackstepping(3, phi3, [c1, c2, c3], gamma=gamma, Gamma=Gamma, eta=eta, robust_eps=eps)
    rng = np.random.default_rng(2)
    for _ in range(100):
        x, z, r = _random_point(rng, 3, 2)
        theta, rho, D = z[:2], z[2], z[3]
        yr, yr1, yr2, yr3 = r
        z1 = x[0] - yr
        alpha1 = -c1 * z1
        z2 = x[1] - yr1 - alpha1
        # alpha2 = -c2 z2 - z1 + (d a1/d x1) x2 + (d a1/d yr) yr' = -c2 z2 - z1 - c1 x2 + c1 yr'
        alpha2 = -c2 * z2 - z1 - c1 * x[1] + c1 * yr1
        # its partials (z2 = x2 - yr' + c1 (x1 - yr)):
        da2_dx1, da2_dx2 = -c2 * c1 - 1.0, -c2 - c1
        da2_dyr, da2_dyr1 = c2 * c1 + 1.0, c2 + c1
        z3 = x[2] - yr2 - alpha2
        ph = np.array([x[0] * x[2], np.cos(x[1])])
        abar3 = (-c3 * z3 - z2 - theta @ ph + yr3 + da2_dx1 * x[1] + da2_dx2 * x[2] + da2_dyr * yr1
                 + da2_dyr1 * yr2 - D * np.tanh(z3 / eps))
        u, zdot = _eval(ctrl, x, z, r)
        np.testing.assert_allclose(u, rho * abar3, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            zdot, np.concatenate([Gamma * ph * z3, [-gamma * abar3 * z3], [eta * abs(z3)]]), rtol=1e-12,
            atol=1e-12,
        )


@pytest.mark.parametrize("n", [1, 4])
def test_recursion_gives_the_backstepping_error_dynamics(n):
    """With exact estimates and no displacement the z's obey z1' = -c1 z1 + z2,
    z_i' = -z_{i-1} - c_i z_i + z_{i+1}, z_n' = -z_{n-1} - c_n z_n: checked by central differences of z along
    the plant x_n' = theta^T phi + u / rho and the reference shift r_k' = r_{k+1}."""
    cs = np.linspace(1.0, 2.0, n)
    theta = np.array([0.7])

    def phi(x):
        return ca.sin(x[n - 1]) + x[0] ** 2

    ctrl = AdaptiveBackstepping(n, phi, cs, gamma=1.0, Gamma=1.0, eta=1.0, robust="sign")
    rho = 0.3
    rng = np.random.default_rng(3)
    zf = ctrl.diagnostics_function
    for _ in range(20):
        x = rng.uniform(-1, 1, n)
        r = rng.uniform(-1, 1, n + 1)
        zc = np.concatenate([theta, [rho, 0.0]])
        u = float(ctrl.law_function(x, zc, r, 0.0))
        xdot = np.concatenate([x[1:], [theta[0] * (np.sin(x[n - 1]) + x[0] ** 2) + u / rho]])
        rdot = np.concatenate([r[1:], [rng.uniform(-1, 1)]])
        hstep = 1e-5

        def zs(t, x=x, xdot=xdot, zc=zc, r=r, rdot=rdot):
            return np.asarray(zf(x + t * xdot, zc, r + t * rdot, 0.0)).ravel()[:n]

        dz = (zs(hstep) - zs(-hstep)) / (2 * hstep)
        Z = zs(0.0)
        A = np.diag(-cs) + np.diag(np.ones(n - 1), 1) - np.diag(np.ones(n - 1), -1)
        np.testing.assert_allclose(dz, A @ Z, rtol=1e-6, atol=1e-6)


# -- (c) the paper's examples ----------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_example1_tracks_like_table1(mode):
    sc = h.examples.example1()
    ctrl = sc.controller("abc")
    assert ctrl.parameters["c"] == [15.0, 15.0] and ctrl.gamma == ctrl.eta == 0.5
    res = h.simulate(sc, "abc", mode=mode)
    mse = res.mse()
    paper = sc.paper_mse["abc"]
    print(f"example 1 ABC ({mode}): MSE 0-20 s = {mse:.4e}, paper Table 1: {paper:.4e}")
    assert paper / 10 < mse < paper * 10
    assert np.max(np.abs(res.e[res.t >= 1.0])) < 0.02


@pytest.mark.parametrize(("example", "mode", "dt"), [
    ("example2", "continuous", 1e-3), ("example2", "sampled", 1e-3),
    ("example3", "continuous", 1e-3), ("example3", "sampled", 2e-4),
])
def test_examples_2_and_3_track(example, mode, dt):
    sc = h.examples.get(example)
    res = h.simulate(sc, "abc", mode=mode, dt=dt)
    mse = res.mse()
    print(f"{example} ABC ({mode}, dt={dt:g}): MSE 0-20 s = {mse:.4e}, paper: {sc.paper_mse['abc']}")
    assert np.isfinite(mse)
    if sc.paper_mse["abc"] is not None:  # Table 4
        assert sc.paper_mse["abc"] / 10 < mse < sc.paper_mse["abc"] * 10
    assert np.max(np.abs(res.e[res.t >= 1.0])) < 0.01


def test_example_regressors():
    """Example 1's regressor is the drift of (31) itself: theta = a = 1 reproduces F."""
    sc = h.examples.example1()
    ctrl = sc.controller("abc")
    assert ctrl.p == 1
    rng = np.random.default_rng(4)
    for x in rng.uniform(-3, 3, (10, 2)):
        zc = np.array([1.0, 1.0, 0.0])
        th_phi = float(ctrl.diagnostics_function(x, zc, np.zeros(3), 0.0)[3])
        assert th_phi == pytest.approx(float(sc.plant.F(x, 0.0)), rel=1e-12, abs=1e-14)
    assert h.examples.example2().controller("abc").p == 2
    assert h.examples.example3().controller("abc").p == 3
    # rho_hat(0) = 1/(g(x0, 0) c)
    assert ctrl.rho_hat0 == pytest.approx(1.0 / ((2 + np.sin(0.0)) * PAPER_HYSTERESIS["c"]))


# -- (d) Lyapunov check ------------------------------------------------------------------------------------
def _V(res, ctrl, theta, b, c, D):
    """V = sum z_i^2/2 + theta~^T Gamma^-1 theta~/2 + b c rho~^2/(2 gamma) + D~^2/(2 eta), tilde = true - hat."""
    n = ctrl.n
    zs = np.column_stack([res.diagnostics[f"z_{i + 1}"] for i in range(n)])
    th_t = theta[None, :] - res.params["theta_hat"]
    rho_t = 1.0 / (b * c) - res.params["rho_hat"][:, 0]
    D_t = D - res.params["D_hat"][:, 0]
    return (0.5 * np.sum(zs**2, axis=1) + 0.5 * np.sum(th_t**2 / ctrl.Gamma, axis=1)
            + b * c * rho_t**2 / (2 * ctrl.gamma) + D_t**2 / (2 * ctrl.eta)), zs


def test_lyapunov_nonincreasing_on_constant_b_plant():
    """On a plant of [20]'s class (x2' = theta^T phi + b w, b constant) V obeys, exactly,
    V' = -sum c_i z_i^2 + (b d1 z2 - D|z2|) + D_hat (|z2| - z2 tanh(z2/eps)) + b c (u - u_cmd) z2,
    where the last term is the continuous mode's actuator lag (w is driven by the actuator state u). With
    D = b (c - B)/alpha >= b |d1| (Lemma 1), V(t) - V(s) <= int_s^t (-sum c z^2 + 0.2785 eps D_hat
    + b c |u - u_cmd| |z2|) dt; checked on every output interval."""
    theta, b = np.array([1.0, -0.5]), 2.0
    hyst = h.BacklashLike(**PAPER_HYSTERESIS)

    def phi(x):
        return ca.vertcat((1 - ca.exp(-x[1])) / (1 + ca.exp(-x[1])), ca.sin(x[0]))

    plant = h.Plant(2, F=lambda x, t: theta[0] * phi(x)[0] + theta[1] * phi(x)[1], g=lambda x, t: b,
                    hysteresis=hyst)
    eps = 1e-2
    ctrl = AdaptiveBackstepping.for_plant(plant, phi, 15.0, gamma=0.5, Gamma=0.5, eta=0.5, robust_eps=eps)
    sc = h.Scenario("constant_b", plant, h.sinusoid(0.5, 2.3), [0.3, 0.0], {"abc": ctrl}, T=10.0)
    res = h.simulate(sc, "abc", tau=1e-4, rtol=1e-10, atol=1e-12)
    c = hyst.slope
    d1 = res.omega - c * res.u
    assert np.max(np.abs(d1)) <= hyst.displacement_bound * (1 + 1e-9)
    D = b * hyst.displacement_bound
    V, zs = _V(res, ctrl, theta, b, c, D)
    bound_rate = (-np.sum(ctrl.c * zs**2, axis=1) + 0.2785 * eps * res.params["D_hat"][:, 0]
                  + b * c * np.abs(res.u - res.u_cmd) * np.abs(zs[:, 1]))
    allowed = 0.5 * (bound_rate[1:] + bound_rate[:-1]) * np.diff(res.t)
    dV = np.diff(V)
    excess = dV - allowed
    print(f"V(0) = {V[0]:.4g}, V(T) = {V[-1]:.4g}; max increase of V over a step {dV.max():.3g}; "
          f"max excess over the bound {excess.max():.3g}")
    assert np.all(excess <= 1e-6)
    assert V[-1] < V[0] - 1.0  # and it is not vacuous: V falls (the z's start with sum z_i^2/2 = 5.7)
    # the smoothing and the lag are what let V rise at all: how much in total
    rise = np.sum(np.maximum(dV, 0.0))
    print(f"total rise of V over the run: {rise:.3g}")
    assert rise <= np.sum(np.maximum(allowed, 0.0)) + 1e-6 * dV.size


def test_lyapunov_along_example1_shows_the_gap():
    """Example 1's gain b = 2 + sin(x1 x2) is not constant, so the proof does not cover it: V (with the
    nominal b = 2, theta = a = 1, D = 3 (c - B)/alpha for the largest b) need not decrease. We report how much
    it rises and check, as an observation of this run rather than a theorem, that it is non-increasing up to
    the robust term's smoothing allowance 0.2785 eps D_hat per unit time (plus the actuator lag's share)."""
    sc = h.examples.example1()
    ctrl = sc.controller("abc")
    res = h.simulate(sc, "abc", T=10.0)
    hyst = sc.plant.hysteresis
    b, c = 2.0, hyst.slope
    V, zs = _V(res, ctrl, np.array([1.0]), b, c, 3.0 * hyst.displacement_bound)
    dV = np.diff(V)
    slack = 0.2785 * ctrl.robust_eps * res.params["D_hat"][:, 0] + 3.0 * c * np.abs(res.u - res.u_cmd) * np.abs(
        zs[:, 1])
    allowed = 0.5 * (slack[1:] + slack[:-1]) * np.diff(res.t)
    print(f"example 1: V(0) = {V[0]:.4g}, V(10) = {V[-1]:.4g}, total rise {np.sum(np.maximum(dV, 0)):.3g}, "
          f"largest step increase {dV.max():.3g}")
    assert np.all(dV <= allowed + 1e-9)
    assert V[-1] < V[0] - 1.0


# -- (e) bad inputs ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kw", "word"), [
    (dict(c=[1.0, -1.0]), "c_2"),
    (dict(c=0.0), "c"),
    (dict(c=[1.0, 2.0, 3.0]), "c"),
    (dict(gamma=0.0), "gamma"),
    (dict(gamma=-1.0), "gamma"),
    (dict(Gamma=-0.5), "Gamma"),
    (dict(eta=0.0), "eta"),
    (dict(n=0), "n"),
    (dict(n=2.5), "n"),
    (dict(phi=lambda x: ca.repmat(x, 1, 2)), "phi"),
    (dict(phi=lambda x: x.T), "phi"),
    (dict(phi=lambda x: x[5]), "phi"),
    (dict(phi=lambda x: x[0] * ca.SX.sym("q")), "phi"),
    (dict(phi=3.0), "phi"),
    (dict(theta_hat0=[0.0]), "theta_hat0"),
    (dict(rho_hat0=0.0), "rho_hat0"),
    (dict(D_hat0=-1.0), "D_hat0"),
    (dict(robust="sat"), "robust"),
    (dict(robust_eps=0.0), "robust_eps"),
])
def test_bad_inputs(kw, word):
    args = dict(n=2, phi=phi2, c=1.0, gamma=1.0, Gamma=1.0, eta=1.0)
    args.update(kw)
    with pytest.raises(ParameterError, match=word):
        AdaptiveBackstepping(**args)


def test_wrong_order_for_scenario_and_replace():
    sc = h.examples.example1()
    ctrl3 = AdaptiveBackstepping(3, lambda x: x[0], 1.0, gamma=1.0, Gamma=1.0, eta=1.0)
    with pytest.raises(ParameterError, match="order"):
        h.simulate(sc, ctrl3)
    c = sc.controller("abc")
    c2 = c.replace(robust="sign", c=[15.0, 20.0])
    assert c2.robust == "sign" and c2.c.tolist() == [15.0, 20.0] and c2.rho_hat0 == c.rho_hat0
    assert c2.blocks == {"theta_hat": 1, "rho_hat": 1, "D_hat": 1}
    with pytest.raises(ParameterError, match="unknown"):
        c.replace(k=1)
    with pytest.raises(ParameterError, match="c_1"):
        c.replace(c=[-1.0, 1.0])
