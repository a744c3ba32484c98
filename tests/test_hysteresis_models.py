"""Hysteresis models beyond the paper (#9): each against an independent transcription of its definition."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hysfuzz as h
from hysfuzz.errors import ParameterError
from hysfuzz.hysteresis import (
    Backlash,
    BacklashLike,
    BoucWen,
    DeadZone,
    GeneralizedDuhem,
    PrandtlIshlinskii,
)

C, B, ALPHA = 3.1635, 0.345, 1.0
RHO = (C - B) / ALPHA


def _play(u, r, y0):
    """Direct play-operator recurrence, transcribed from Brokate-Sprekels (2.3): y_k = max(u_k - r, min(u_k + r, y))."""
    y = np.empty_like(u)
    prev = y0
    for k, uk in enumerate(u):
        prev = min(max(prev, uk - r), uk + r)
        y[k] = prev
    return y


def _models():
    return {
        "bouc_wen": BoucWen(C + RHO, C / (C + RHO)),
        "duhem": GeneralizedDuhem.backlash_like(ALPHA, B, C),
        "pi": PrandtlIshlinskii.uniform(C, RHO, 6),
        "backlash": Backlash(0.8, C),
        "dead_zone": DeadZone(C, 0.8),
    }


# -- Bouc-Wen -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("params", [dict(A=1.0, beta=0.5, gamma=0.5, n=1.0), dict(A=1.5, beta=0.8, gamma=-0.2, n=2.0)])
def test_bouc_wen_matches_scipy_on_its_ode(params):
    k, a = 4.0, 0.4
    m = BoucWen(k, a, **params)
    A, be, ga, n = params["A"], params["beta"], params["gamma"], params["n"]

    def rhs(t, z):  # the Bouc-Wen ODE in time for u = 1.5 sin t, written out independently
        ud = 1.5 * np.cos(t)
        return [A * ud - be * abs(ud) * abs(z[0]) ** (n - 1) * z[0] - ga * ud * abs(z[0]) ** n]

    t = np.linspace(0.0, 4 * np.pi, 4001)  # samples on the reversals t = pi/2 + j pi
    u = 1.5 * np.sin(t)
    sol = solve_ivp(rhs, (0, t[-1]), [0.0], t_eval=t, rtol=1e-11, atol=1e-13, max_step=0.01)
    w_ref = a * k * u + (1 - a) * k * sol.y[0]
    np.testing.assert_allclose(m.response(u), w_ref, atol=1e-7)
    # the continuous-time rate is the same ODE
    z = 0.3
    np.testing.assert_allclose(float(m.state_rate(u[5], 1.5 * np.cos(t[5]), z)), rhs(t[5], [z])[0], rtol=1e-14)


def test_bouc_wen_bound_and_slope():
    m = BoucWen(6.0, 0.5, A=2.0, beta=0.6, gamma=0.2, n=2.0)
    assert m.z_bound == pytest.approx((2.0 / 0.8) ** 0.5)
    assert m.slope == pytest.approx(3.0)
    assert m.displacement_bound == pytest.approx(3.0 * m.z_bound)
    u = 5 * np.sin(np.linspace(0, 20, 5000))
    d = m.response(u) - m.slope * u
    assert np.max(np.abs(d)) <= m.displacement_bound * (1 + 1e-9)
    assert np.max(np.abs(d)) > 0.99 * m.displacement_bound  # saturates close to z_0 for a large input


@pytest.mark.parametrize(
    "kw, word",
    [(dict(k=0), "k"), (dict(a=0), "a"), (dict(a=1), "a"), (dict(A=-1), "A"),
     (dict(beta=-0.5, gamma=0.2), r"beta \+ gamma"),
     (dict(beta=0.1, gamma=0.5), "beta - gamma"), (dict(n=0.5), "n"), (dict(substeps=0), "substeps"),
     (dict(k=float("nan")), "k")],
)
def test_bouc_wen_validation(kw, word):
    args = dict(k=1.0, a=0.5, A=1.0, beta=0.5, gamma=0.5, n=1.0)
    args.update(kw)
    with pytest.raises(ParameterError, match=word):
        BoucWen(**args)


# -- Duhem ---------------------------------------------------------------------------------------------------
def test_duhem_backlash_like_instance_matches_the_paper_model():
    rng = np.random.default_rng(1)
    u = np.concatenate([[0.0], np.cumsum(rng.normal(scale=0.02, size=3000))])
    bl = BacklashLike(ALPHA, B, C)
    du = GeneralizedDuhem.backlash_like(ALPHA, B, C)
    np.testing.assert_allclose(du.response(u, 0.0), bl.response(u, 0.0), atol=1e-10, rtol=0)
    # the continuous rate is (2) as well
    for uu, ud, w in [(0.3, 1.2, -0.4), (-0.7, -2.0, 1.1)]:
        assert float(du.state_rate(uu, ud, w)) == pytest.approx(float(bl.state_rate(uu, ud, w)), rel=1e-14)
    assert du.slope == C and du.displacement_bound == pytest.approx(RHO)


def test_duhem_user_slopes_and_validation():
    m = GeneralizedDuhem(lambda w, u: 2.0 + 0 * w, lambda w, u: 1.0 + 0 * u)  # piecewise-linear: w' = 2 u'+, u'-
    u = np.array([0.0, 1.0, 0.5, 2.0])
    np.testing.assert_allclose(m.response(u, 0.0), [0.0, 2.0, 1.5, 4.5], atol=1e-14)
    with pytest.raises(ParameterError, match="slope"):
        _ = m.slope
    with pytest.raises(ParameterError, match="f must be a callable"):
        GeneralizedDuhem(1.0, lambda w, u: w)
    with pytest.raises(ParameterError, match="g must build"):
        GeneralizedDuhem(lambda w, u: w, lambda w, u: np.exp(np.array([1.0, 2.0])) * "x")
    with pytest.raises(ParameterError, match="slope"):
        GeneralizedDuhem(lambda w, u: w, lambda w, u: w, slope=-1.0)
    with pytest.raises(ParameterError, match="B"):
        GeneralizedDuhem.backlash_like(1.0, 4.0, 3.0)


# -- plays and Prandtl-Ishlinskii --------------------------------------------------------------------------------
def test_backlash_against_the_play_definition():
    rng = np.random.default_rng(2)
    u = np.concatenate([[0.0], np.cumsum(rng.normal(scale=0.3, size=500))])
    m = Backlash(0.7, 2.5)
    np.testing.assert_allclose(m.response(u), 2.5 * _play(u, 0.7, 0.0), atol=1e-14)


def test_prandtl_ishlinskii_against_a_play_recurrence():
    rng = np.random.default_rng(3)
    u = np.concatenate([[0.0], np.cumsum(rng.normal(scale=0.2, size=800))])
    r = np.array([0.0, 0.1, 0.35, 0.6, 1.2])
    p = np.array([0.8, 0.5, 0.3, 0.9, 0.2])
    m = PrandtlIshlinskii(r, p)
    ref = sum(pi * _play(u, ri, 0.0) for ri, pi in zip(r, p, strict=True))
    np.testing.assert_allclose(m.response(u), ref, atol=1e-13)
    assert m.slope == pytest.approx(p.sum())
    assert m.displacement_bound == pytest.approx(float(p @ r))


def test_prandtl_ishlinskii_inverse_is_the_identity():
    rng = np.random.default_rng(4)
    v = np.concatenate([[0.0], np.cumsum(rng.normal(scale=0.3, size=2000))])
    m = PrandtlIshlinskii([0.0, 0.2, 0.5, 0.9], [1.0, 0.6, 0.4, 0.3])
    inv = m.inverse()
    assert inv.slope == pytest.approx(1.0 / m.slope)  # the inverse weights telescope to 1/c
    np.testing.assert_allclose(m.response(inv.response(v)), v, atol=1e-9, rtol=0)
    np.testing.assert_allclose(inv.response(m.response(v)), v, atol=1e-9, rtol=0)
    np.testing.assert_allclose(inv.inverse().r, m.r, atol=1e-12)
    np.testing.assert_allclose(inv.inverse().p, m.p, atol=1e-12)


def test_play_rate_definition():
    # at the upper boundary, moving up: y' = u'; moving down: frozen; inside the band: frozen
    assert float(h.hysteresis.play_rate(1.0, 2.0, 0.5, 0.5)) == 2.0
    assert float(h.hysteresis.play_rate(1.0, -2.0, 0.5, 0.5)) == 0.0
    assert float(h.hysteresis.play_rate(0.7, 2.0, 0.5, 0.5)) == 0.0
    assert float(h.hysteresis.play_rate(0.0, -3.0, 0.5, 0.5)) == -3.0


@pytest.mark.parametrize(
    "args, word",
    [(([], []), "at least one"), (([0.0, 0.1], [1.0]), "one weight"), (([-0.1, 0.2], [1, 1]), "non-negative"),
     (([0.0, 0.2, 0.2], [1, 1, 1]), "strictly increasing"), (([0.0, 0.2], [1.0, -1.0]), "partial sums"),
     (([0.0, np.inf], [1, 1]), "finite")],
)
def test_prandtl_ishlinskii_validation(args, word):
    with pytest.raises(ParameterError, match=word):
        PrandtlIshlinskii(*args)


def test_prandtl_ishlinskii_inverse_needs_identity_play():
    with pytest.raises(ParameterError, match="r\\[0\\] = 0"):
        PrandtlIshlinskii([0.1, 0.3], [1.0, 1.0]).inverse()


@pytest.mark.parametrize("kw, word", [(dict(r=0.0), "r must be positive"), (dict(m=-1.0), "m must be positive")])
def test_backlash_validation(kw, word):
    args = dict(r=0.5, m=1.0)
    args.update(kw)
    with pytest.raises(ParameterError, match=word):
        Backlash(**args)
    with pytest.raises(ParameterError, match="not reachable"):
        Backlash(0.5, 1.0).initial_state(0.0, 2.0)


# -- dead zone -----------------------------------------------------------------------------------------------
def test_dead_zone_against_its_definition():
    u = np.linspace(-3, 3, 601)
    m = DeadZone(2.0, 0.5, m_l=1.5, b_l=-1.0)
    ref = np.where(u >= 0.5, 2.0 * (u - 0.5), np.where(u <= -1.0, 1.5 * (u + 1.0), 0.0))
    np.testing.assert_allclose(m.response(u), ref, atol=1e-14)
    assert m.displacement_bound == np.inf
    sym = DeadZone(2.0, 0.5)
    assert sym.slope == 2.0 and sym.displacement_bound == 1.0
    assert sym.n_states == 0 and sym.initial_state(0.0, 0.0).size == 0


@pytest.mark.parametrize(
    "kw, word", [(dict(m_r=0.0), "m_r"), (dict(m_l=-1.0), "m_l"), (dict(b_r=-0.1), "b_r"), (dict(b_l=0.2), "b_l")]
)
def test_dead_zone_validation(kw, word):
    args = dict(m_r=1.0, b_r=0.5)
    args.update(kw)
    with pytest.raises(ParameterError, match=word):
        DeadZone(**args)


# -- the interface, the plants and both simulation modes -----------------------------------------------------------
@pytest.mark.parametrize("name", list(_models()))
def test_every_model_is_symbolic_and_branch_free(name):
    m = _models()[name]
    hs = ca.SX.sym("h", m.n_states)
    u0, u1, ud = ca.SX.sym("u0"), ca.SX.sym("u1"), ca.SX.sym("ud")
    f = ca.Function("f", [hs, u0, u1, ud], [ca.SX(m.exact_step(u0, u1, hs)) if m.n_states else ca.SX(0, 1),
                                             ca.SX(m.state_rate(u1, ud, hs)) if m.n_states else ca.SX(0, 1),
                                             m.output(u1, hs)])
    assert f.n_out() == 3
    h0 = m.initial_state(0.0)
    np.testing.assert_allclose(np.asarray(f(h0, 0.0, 0.0, 0.0)[0]).reshape(-1), h0)  # no motion, no change


@pytest.mark.parametrize("name", list(_models()))
@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_every_model_simulates_in_both_modes(name, mode):
    sc = h.examples.example1()
    m = _models()[name]
    sc = sc.replace(plant=sc.plant.with_hysteresis(m), T=1.0)
    res = h.simulate(sc, mode=mode)
    assert res.status == "ok"
    assert res.omega.shape == res.t.shape
    # the recorded output is the model's response to the recorded (held) input, from rest at u0 = 0
    if mode == "sampled":
        np.testing.assert_allclose(res.omega, m.response(np.concatenate([[0.0], res.u]), 0.0)[1:], atol=1e-9)
    assert res.mse() < 0.02  # the IAFC still tracks over the first second (nominal model: 0.0104)


def test_iafc_for_plant_reads_slope_and_bound():
    sc = h.examples.example1()
    pi = PrandtlIshlinskii.uniform(C, RHO)
    plant = sc.plant.with_hysteresis(pi)
    base = sc.controller("iafc")
    ctrl = h.IAFC.for_plant(plant, base.basis_f, base.basis_g, base.k, gamma1=35.0, gamma2=1.0,
                            theta_f0=base.theta_f0, theta_g0=base.theta_g0)
    assert ctrl.c == pytest.approx(C) and ctrl.d == pytest.approx(RHO)


def test_feedforward_inverse_compensates_exactly_in_sampled_mode():
    sc = h.examples.example1().replace(T=1.0)
    pi = PrandtlIshlinskii.uniform(C, RHO, 5)
    sc = sc.replace(plant=sc.plant.with_hysteresis(pi))
    ff = h.FeedForwardCompensated(sc.controller("iafc").replace(c=1.0, d=0.0), pi.inverse())
    assert ff.blocks["ff_h"] == 5 and ff.blocks["ff_v"] == 1
    res = h.simulate(sc, ff, mode="sampled")
    np.testing.assert_allclose(res.omega, res.diagnostics["v"], atol=1e-9)  # w = PI[PI^-1[v]] = v
    res_c = h.simulate(sc, ff, mode="continuous")
    assert res_c.status == "ok"
    # C code generation of the sampled controller with the inverse inside (what the code generator exports)
    src = ca.CodeGenerator("ff_step.c")
    src.add(ff.step_function(1e-3))
    assert "ff_step" in src.dump()
