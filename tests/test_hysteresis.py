"""Backlash-like hysteresis, paper (2)-(10): the exact update against scipy on the ODE, and the closed forms."""

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hysfuzz import BacklashLike, ParameterError

B4, C4 = 0.345, 1.345  # the Fig. 4 set-up


def _ode_reference(model, t, alpha):
    """scipy on (2) with the analytic du/dt of u = 10 sin(2.5 t): an independent integration."""
    def f(tt, w):
        u = 10 * np.sin(2.5 * tt)
        ud = 25 * np.cos(2.5 * tt)
        return [alpha * abs(ud) * (model.c * u - w[0]) + model.B * ud]

    sol = solve_ivp(f, (t[0], t[-1]), [0.0], t_eval=t, method="DOP853", rtol=1e-11, atol=1e-12, max_step=1e-3)
    return sol.y[0]


@pytest.mark.parametrize("alpha", [0.1, 1.0, 5.0])
def test_response_matches_scipy_on_the_ode(alpha):
    m = BacklashLike(alpha, B4, C4)
    t = np.linspace(0.0, 6.0, 60001)
    u = 10 * np.sin(2.5 * t)
    w = m.response(u)
    w_ref = _ode_reference(m, t, alpha)
    # exact between samples where u is monotone; near the turning points the sampled path cuts the corner by
    # O(dt^2) in u, so the difference is tiny but not zero
    assert np.max(np.abs(w - w_ref)) < 1e-6 * max(1.0, alpha)


@pytest.mark.parametrize("alpha", [1.0, 5.0])
def test_displacement_settles_on_the_lemma1_bound(alpha):
    """Fig. 4 / Assumption 2: d(u) -> -sgn(du/dt) (c - B)/alpha on each branch (Lemma 1, (9)-(10))."""
    m = BacklashLike(alpha, B4, C4)
    t = np.linspace(0.0, 8.0, 80001)
    u = 10 * np.sin(2.5 * t)
    d = m.displacement(u)
    s = np.sign(np.cos(2.5 * t))
    # just before each turning point the input has moved 20 units monotonically: e^{-20 alpha} is negligible
    before_turn = np.where(np.diff(s) != 0)[0] - 1
    before_turn = before_turn[before_turn > 1000]
    assert before_turn.size >= 4
    # the first rise from rest covers only 0 -> u: there d = -(c - B)/alpha (1 - e^{-alpha u}) exactly
    first = before_turn[0]
    assert d[first] == pytest.approx(-(C4 - B4) / alpha * (1 - np.exp(-alpha * u[first])), abs=1e-9)
    later = before_turn[1:]
    expected = -s[later] * (C4 - B4) / alpha
    np.testing.assert_allclose(d[later], expected, atol=1e-6)
    assert m.displacement_bound == pytest.approx((C4 - B4) / alpha)


def test_loops_run_counter_clockwise_for_positive_alpha():
    m = BacklashLike(1.0, B4, C4)
    period = 2 * np.pi / 2.5
    t = np.linspace(0.0, 5 * period, 100001)
    u_all = 10 * np.sin(2.5 * t)
    w_all = m.response(u_all)
    u, w = u_all[-20001:], w_all[-20001:]  # the last period, in steady state
    # shoelace signed area in the (u, w) plane: positive for a counter-clockwise loop
    area = 0.5 * np.sum(u[:-1] * w[1:] - u[1:] * w[:-1])
    assert area > 1.0


def test_explicit_forms_are_the_first_reversal_branches_from_rest():
    """(8) is the descending branch after rising from rest to u_s; (7) the ascending one after falling to -u_s."""
    alpha, B, c, us = 1.0, 0.345, 3.1635, 10.0
    m = BacklashLike(alpha, B, c)
    up = np.linspace(0, us, 2001)
    down = np.linspace(us, -us, 4001)
    w = m.response(np.concatenate([up, down[1:]]))
    np.testing.assert_allclose(w[2000:], m.explicit(down, -1, us), rtol=0, atol=1e-10)
    w2 = m.response(np.concatenate([-up, -down[1:]]))
    np.testing.assert_allclose(w2[2000:], m.explicit(-down, +1, us), rtol=0, atol=1e-10)


def test_exact_step_symbolic_equals_numeric_and_is_branch_free():
    m = BacklashLike(1.0, 0.345, 3.1635)
    a, b, h = ca.SX.sym("a"), ca.SX.sym("b"), ca.SX.sym("h")
    f = ca.Function("f", [a, b, h], [m.exact_step(a, b, h)])
    rng = np.random.default_rng(1)
    for _ in range(50):
        u0, u1, w0 = rng.normal(size=3) * 3
        assert float(f(u0, u1, w0)) == pytest.approx(float(m.exact_step(u0, u1, w0)), abs=1e-13)
    assert float(m.exact_step(0.7, 0.7, 1.23)) == 1.23  # no motion, no change


def test_rate_is_equation_2_for_numpy_and_casadi():
    m = BacklashLike(2.0, 0.5, 1.5)
    u, ud, w = 0.3, -0.7, 0.1
    expected = 2.0 * 0.7 * (1.5 * 0.3 - 0.1) + 0.5 * -0.7
    assert m.rate(u, ud, w) == pytest.approx(expected)
    U, UD, W = ca.SX.sym("u"), ca.SX.sym("ud"), ca.SX.sym("w")
    f = ca.Function("r", [U, UD, W], [m.rate(U, UD, W)])
    assert float(f(u, ud, w)) == pytest.approx(expected)


def test_response_is_fast_path_equal_to_the_sample_loop_on_a_long_path():
    m = BacklashLike(1.0, 0.345, 3.1635)
    rng = np.random.default_rng(3)
    u = np.cumsum(rng.normal(scale=0.5, size=5000))
    w = m.response(u, omega0=0.2)
    ref = np.empty_like(u)
    ref[0] = 0.2
    for k in range(1, u.size):
        ref[k] = m.exact_step(u[k - 1], u[k], ref[k - 1])
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(alpha=0.0, B=0.345, c=1.0), "alpha"),
        (dict(alpha=np.nan, B=0.345, c=1.0), "alpha"),
        (dict(alpha=np.inf, B=0.345, c=1.0), "alpha"),
        (dict(alpha=1.0, B=0.345, c=0.3), "c must exceed B"),
        (dict(alpha=1.0, B=0.345, c=0.345), "c must exceed B"),
        (dict(alpha=1.0, B=-1.0, c=1.0), "B must be positive"),
        (dict(alpha=1.0, B=0.3, c=np.nan), "c"),
    ],
)
def test_bad_parameters_name_the_parameter(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        BacklashLike(**kwargs)


def test_response_rejects_bad_paths():
    m = BacklashLike(1.0, 0.345, 3.1635)
    with pytest.raises(ParameterError, match="u must be finite"):
        m.response(np.array([0.0, np.nan]))
    with pytest.raises(ParameterError, match="one-dimensional"):
        m.response(np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="u_s must be positive"):
        m.explicit(np.zeros(3), 1, -1.0)
