"""The IAFC, paper (20)-(21), (26)-(28), against an independent numpy transcription written from the paper."""

import casadi as ca
import numpy as np
import pytest

import hysfuzz
from hysfuzz import IAFC, FuzzyBasis, ParameterError, Projection
from hysfuzz.errors import DesignError

CF = [-10.0, -5.0, 0.0, 5.0, 10.0]
CG = [1.0, 1.5, 3.0]


def _basis_np(x, centres):
    """(17) with (32): product of Gaussians exp(-(x_i - c)^2 / 2) over a 2-D grid, normalised (C order)."""
    mus = [np.exp(-((x[i] - np.asarray(centres)) ** 2) / 2) for i in range(2)]
    prod = np.outer(mus[0], mus[1]).ravel()
    return prod / prod.sum()


def _iafc_np(x, th_f, th_g, r, s, *, k=(10.0, 1.0), P=((255, 25), (25, 5)), c=3.1635, d=2.8185, g1=35.0, g2=1.0,
             beta=1.0):
    """(20)-(21) and (26)-(27) as printed, with d(u) = -sgn(u') d (Assumption 2)."""
    xi, eta = _basis_np(x, CF), _basis_np(x, CG)
    e = np.array([r[0] - x[0], r[1] - x[1]])  # e = y_m - y, e' = y_m' - y'
    kte = k[1] * e[0] + k[0] * e[1]  # s^2 + k1 s + k2: k^T e = k2 e + k1 e'
    f_hat, g_hat = th_f @ xi, th_g @ eta
    u_iafc = (-f_hat + r[2] + kte) / (c * g_hat) - (-s * d) / c  # (20): - d(u)/c
    u = u_iafc + beta * r[0]  # (21)
    ePb = e @ np.asarray(P, dtype=float)[:, 1]
    dth_f = -g1 * ePb * xi  # (26)
    dth_g = -g2 * ePb * eta * (c * u_iafc + c * beta * r[0] - s * d)  # (27)
    return u, np.concatenate([dth_f, dth_g]), u_iafc


@pytest.fixture(scope="module")
def ctrl():
    return hysfuzz.examples.example1().controller("iafc")


def test_law_and_rates_match_the_numpy_transcription(ctrl):
    rng = np.random.default_rng(7)
    for _ in range(200):
        x = rng.uniform(-3, 3, 2)
        th_f = rng.uniform(-2, 2, 25)
        th_g = rng.uniform(0.2, 2, 9)
        r = rng.uniform(-2, 2, 3)
        s = rng.choice([-1.0, 0.0, 1.0])
        z = np.concatenate([th_f, th_g])
        u_ref, rate_ref, ui_ref = _iafc_np(x, th_f, th_g, r, s)
        assert float(ctrl.law_function(x, z, r, s)) == pytest.approx(u_ref, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(np.asarray(ctrl.rate_function(x, z, r, s)).ravel(), rate_ref, rtol=1e-11,
                                   atol=1e-11)
        diag = np.asarray(ctrl.diagnostics_function(x, z, r, s)).ravel()
        assert diag[list(ctrl.diagnostic_names).index("u_iafc")] == pytest.approx(ui_ref, rel=1e-12, abs=1e-12)


def test_paper_defaults_of_example1(ctrl):
    np.testing.assert_allclose(ctrl.P, [[255, 25], [25, 5]])
    assert ctrl.d == pytest.approx((3.1635 - 0.345) / 1.0)  # Lemma 1 bound as the default d
    assert ctrl.blocks == {"theta_f": 25, "theta_g": 9}
    z0 = ctrl.initial_state()
    assert z0.shape == (34,) and np.all((z0 >= 0) & (z0 <= 1))
    # the same seed gives the same draw; another seed another
    np.testing.assert_array_equal(z0, hysfuzz.examples.example1(seed=0).controller("iafc").initial_state())
    assert not np.array_equal(z0, hysfuzz.examples.example1(seed=1).controller("iafc").initial_state())


def test_step_function_is_euler_with_the_direction_memory(ctrl):
    Ts = 1e-3
    step = ctrl.step_function(Ts)
    rng = np.random.default_rng(3)
    x, r = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 3)
    z = np.concatenate([rng.uniform(0, 1, 25), rng.uniform(0.5, 1, 9)])
    u0, _, _ = _iafc_np(x, z[:25], z[25:], r, 0.0)
    v = u0  # uncompensated command (s = 0)
    # memory [p, s_prev]: s = sat((v - p) / width), band = width = 0.1 (docs/direction.md)
    for p_prev, s_prev, s_expected in [
        (v - 1.0, 1.0, 1.0),    # moving up, v well above the play: +1
        (v - 0.05, 1.0, 0.5),   # in the boundary layer: linear
        (v + 0.03, 1.0, -0.3),  # retreated past the play output, still in the layer
        (v + 0.2, 1.0, -1.0),   # retreated by more than the layer: -1
        (v + 1.0, -1.0, -1.0),  # moving down, still falling
        (v - 0.2, -1.0, 1.0),   # rose by more than the layer: +1
        (v, 0.0, 0.0),          # at the play output: no compensation
    ]:
        z_next, u, m_next = step(z, x, r, [p_prev, s_prev])
        u_ref, rate_ref, _ = _iafc_np(x, z[:25], z[25:], r, s_expected)
        assert float(u) == pytest.approx(u_ref, rel=1e-12)
        np.testing.assert_allclose(np.asarray(z_next).ravel(), z + Ts * rate_ref, rtol=1e-12, atol=1e-14)
        assert float(m_next[1]) == pytest.approx(s_expected, abs=1e-12)


def test_the_other_reading_of_k_is_not_the_paper_P():
    # k = [10, 1]: s^2 + 10 s + 1 gives the paper's P with Q = 50 I; the swapped reading does not
    P = hysfuzz.lyapunov_P([10, 1], 50.0)
    np.testing.assert_allclose(P, [[255, 25], [25, 5]], atol=1e-9)
    assert not np.allclose(hysfuzz.lyapunov_P([1, 10], 50.0), P)


def test_projection_rules():
    sc = hysfuzz.examples.example1()
    base = sc.controller("iafc")
    c = base.replace(projection=Projection(eps=0.3, M_g=2.0))
    x, r = np.array([0.5, -0.5]), np.array([0.0, 1.0, 0.0])
    # theta_g at the floor eps with a decreasing unprojected rate -> that element's rate is 0
    th_g = np.full(9, 0.3)
    z = np.concatenate([np.zeros(25), th_g])
    raw = np.asarray(base.rate_function(x, z, r, 1.0)).ravel()[25:]
    proj = np.asarray(c.rate_function(x, z, r, 1.0)).ravel()[25:]
    np.testing.assert_allclose(proj, np.where(raw < 0, 0.0, raw))
    # on the ball |theta_g| = M_g with an outward rate: the radial part is removed
    th_g = np.full(9, 2.0 / 3.0)  # |theta_g| = 2
    z = np.concatenate([np.zeros(25), th_g])
    for s_ in (1.0, -1.0):
        raw = np.asarray(base.rate_function(x, z, r, s_)).ravel()[25:]
        proj = np.asarray(c.rate_function(x, z, r, s_)).ravel()[25:]
        if th_g @ raw > 0:
            expected = raw - th_g * (th_g @ raw) / (th_g @ th_g)
            np.testing.assert_allclose(proj, expected, atol=1e-12)
            assert abs(th_g @ proj) < 1e-12
        else:
            np.testing.assert_allclose(proj, raw)


def test_example3_needs_projection_and_states_it():
    sc = hysfuzz.examples.example3()
    c = sc.controller("iafc")
    assert c.projection is not None and c.projection.eps == 0.1
    assert np.all(c.theta_g0 == 0.1)  # theta_g(0) = 0 raised to the projection floor
    with pytest.raises(ParameterError, match="g-hat <= 0"):
        c.replace(projection=None)


def test_bad_inputs():
    b5, b3 = FuzzyBasis([CF, CF]), FuzzyBasis([CG, CG])
    good = dict(c=3.1635, d=2.8, gamma1=35.0, gamma2=1.0, theta_f0=np.ones(25), theta_g0=np.ones(9))
    IAFC(b5, b3, [10, 1], **good)
    with pytest.raises(ParameterError, match="theta_f0 must have length 25"):
        IAFC(b5, b3, [10, 1], **{**good, "theta_f0": np.ones(24)})
    with pytest.raises(ParameterError, match="theta_g0 must have length 9"):
        IAFC(b5, b3, [10, 1], **{**good, "theta_g0": np.ones(25)})
    with pytest.raises(DesignError, match="not Hurwitz"):
        IAFC(b5, b3, [-1, 1], **good)
    with pytest.raises(ParameterError, match="gamma1 must be positive"):
        IAFC(b5, b3, [10, 1], **{**good, "gamma1": 0.0})
    with pytest.raises(ParameterError, match="basis_f must have 3 inputs"):
        IAFC(b5, b3, [6, 11, 6], **good)
    with pytest.raises(DesignError, match=r"P does not solve \(28\)"):  # P and Q together: P checked against Q
        IAFC(b5, b3, [10, 1], Q=50.0, P=np.eye(2), **good)
    with pytest.raises(ParameterError, match="unknown parameter"):
        IAFC(b5, b3, [10, 1], **good).replace(gamma3=1.0)


def test_law_is_symbolic_for_code_generation(ctrl):
    x, z, r, s = ca.SX.sym("x", 2), ca.SX.sym("z", 34), ca.SX.sym("r", 3), ca.SX.sym("s")
    u = ctrl.law(x, z, r, s)
    assert isinstance(u, ca.SX) and u.shape == (1, 1)
    assert ca.depends_on(u, s) and ca.depends_on(u, z)
