"""Property-based tests (#8, hypothesis): hysteresis (2), fuzzy bases (17) and the IAFC law (20)."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import hysfuzz as h

FAST = settings(max_examples=60, deadline=None)
finite = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False)


@st.composite
def hysteresis(draw):
    alpha = draw(st.floats(0.2, 5.0))
    B = draw(st.floats(0.05, 2.0))
    c = B + draw(st.floats(0.05, 4.0))
    return h.BacklashLike(alpha, B, c)


@FAST
@given(hy=hysteresis(), u0=finite, du=st.floats(-3.0, 3.0), w0=st.floats(-10.0, 10.0), rate=st.floats(0.1, 10.0))
def test_exact_step_equals_the_ode_on_a_monotone_piece(hy, u0, du, w0, rate):
    # independent check: integrate (2) with scipy along u(t) = u0 + rate sgn(du) t, t in [0, |du| / rate]
    T = abs(du) / rate
    udot = np.sign(du) * rate

    def f(t, w):
        return hy.alpha * abs(udot) * (hy.c * (u0 + udot * t) - w) + hy.B * udot

    want = solve_ivp(f, (0.0, T), [w0], rtol=1e-11, atol=1e-11).y[0, -1] if T > 0 else w0
    got = float(hy.exact_step(u0, u0 + du, w0))
    assert abs(got - want) <= 1e-8 * (1 + abs(want))


def _band(hy):
    return (hy.c - hy.B) / hy.alpha  # Lemma 1: |w - c u| <= (c - B)/alpha once inside


@FAST
@given(hy=hysteresis(), steps=st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=60), v0=st.floats(-1.0, 1.0))
def test_band_is_invariant(hy, steps, v0):
    # start inside the band c u -+ (c - B)/alpha and move along any path: w stays inside it
    rho = _band(hy)
    u = np.concatenate([[0.0], np.cumsum(steps)])
    w = hy.response(u, omega0=v0 * rho)
    assert np.all(np.abs(w - hy.c * u) <= rho * (1 + 1e-12) + 1e-12)


@FAST
@given(hy=hysteresis(), steps=st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=60), w0=st.floats(-50.0, 50.0))
def test_band_attracts_and_then_holds(hy, steps, w0):
    # from anywhere, |w - c u| - rho shrinks by exp(-alpha |du|) on every step and once <= 0 stays <= 0
    rho = _band(hy)
    u = np.concatenate([[0.0], np.cumsum(steps)])
    w = hy.response(u, omega0=w0)
    excess = np.abs(w - hy.c * u) - rho
    inside = np.flatnonzero(excess <= 1e-12 * (1 + abs(w0)))
    if inside.size:
        assert np.all(excess[inside[0]:] <= 1e-9 * (1 + abs(w0)))
    grow = np.maximum(excess[1:], 0) - np.maximum(excess[:-1], 0) * np.exp(-hy.alpha * np.abs(np.diff(u)))
    assert np.all(grow <= 1e-9 * (1 + abs(w0)))


@FAST
@given(hy=hysteresis(), steps=st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=30),
       splits=st.lists(st.integers(1, 7), min_size=30, max_size=30))
def test_rate_independence(hy, steps, splits):
    # resample the same path (each monotone segment cut into several pieces, as a slower or faster traverse
    # would be sampled): w at the original points does not change
    u = np.concatenate([[0.0], np.cumsum(steps)])
    fine, idx = [u[0]], [0]
    for k in range(len(steps)):
        m = splits[k]
        fine.extend(u[k] + (u[k + 1] - u[k]) * np.arange(1, m + 1) / m)
        idx.append(len(fine) - 1)
    w = hy.response(u)
    wf = hy.response(np.array(fine))
    np.testing.assert_allclose(wf[idx], w, rtol=1e-10, atol=1e-10)


def test_rate_independence_in_time():
    # the ODE (2) driven by u(t) = sin(t) and by u(s) = sin(s^2) (the same path, traversed at another speed)
    hy = h.BacklashLike(1.0, 0.345, 3.1635)

    def run(phi, dphi, T):
        def f(t, w):
            return hy.rate(np.sin(phi(t)), np.cos(phi(t)) * dphi(t), w)
        return solve_ivp(f, (0, T), [0.0], rtol=1e-10, atol=1e-12, max_step=1e-2).y[0, -1]

    a = run(lambda t: t, lambda t: 1.0, 2.0)
    b = run(lambda s: s**2, lambda s: 2 * s, np.sqrt(2.0))
    assert abs(a - b) < 1e-7


@st.composite
def grid(draw, max_inputs=3):
    n = draw(st.integers(1, max_inputs))
    cs = []
    for _ in range(n):
        p = draw(st.integers(1, 5))
        start = draw(st.floats(-100.0, 100.0))
        gaps = draw(st.lists(st.floats(1e-2, 50.0), min_size=p - 1, max_size=p - 1))
        cs.append(list(start + np.concatenate([[0.0], np.cumsum(gaps)])))
    widths = draw(st.lists(st.floats(1e-3, 100.0), min_size=n, max_size=n))
    return h.FuzzyBasis(cs, widths)


any_float = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=100, deadline=None)
@given(b=grid(), data=st.data())
def test_basis_nonnegative_sums_to_one_anywhere(b, data):
    # any finite x, including far outside the centres where naive Gaussians underflow to 0/0 (1e308, -1e300)
    x = np.array(data.draw(st.lists(any_float, min_size=b.n_inputs, max_size=b.n_inputs)))
    for xi in (np.asarray(b(x)), np.asarray(b.function(x)).ravel()):
        assert np.all(np.isfinite(xi)) and np.all(xi >= 0)
        assert abs(xi.sum() - 1.0) <= 1e-12


@settings(max_examples=60, deadline=None)
@given(b=grid(max_inputs=2), data=st.data())
def test_basis_matches_the_naive_formula_where_it_is_defined(b, data):
    # (17) by its definition, wherever that is computable
    x = np.array([data.draw(st.floats(float(c[0]) - 3 * w, float(c[-1]) + 3 * w))
                  for c, w in zip(b.centres, b.widths, strict=True)])
    mus = [np.exp(-((xi - c) ** 2) / (2 * w**2)) for xi, c, w in zip(x, b.centres, b.widths, strict=True)]
    num = mus[0]
    for m in mus[1:]:
        num = np.outer(num, m).ravel()
    assume(num.sum() > 1e-250)  # the naive ratio is defined (and accurate) only where it does not underflow
    np.testing.assert_allclose(b(x), num / num.sum(), rtol=1e-9, atol=1e-15)


SC = h.examples.example1()
CTRL = SC.controller("iafc")
big = st.floats(-1e6, 1e6)


@settings(max_examples=80, deadline=None)
@given(x=st.lists(big, min_size=2, max_size=2), r=st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
       tf=st.lists(st.floats(-1e3, 1e3), min_size=25, max_size=25),
       tg=st.lists(st.floats(-10.0, 10.0), min_size=9, max_size=9), s=st.sampled_from([-1.0, 0.0, 1.0]),
       eps=st.floats(1e-3, 1.0))
def test_iafc_law_finite_where_ghat_at_least_eps(x, r, tf, tg, s, eps):
    x, tg = np.array(x), np.array(tg)
    ghat = float(CTRL.basis_g(x) @ tg)
    if ghat < eps:  # shift theta_g so that g-hat = eps exactly (the basis sums to one)
        tg = tg + (eps - ghat)
    z = np.concatenate([tf, tg])
    u = float(CTRL.law_function(x, z, r, s))
    zdot = np.asarray(CTRL.rate_function(x, z, r, s)).ravel()
    assert np.isfinite(u) and np.all(np.isfinite(zdot))
    # the sampled step (direction detector included) from rest and from a moving state
    for m in ([0.0, 0.0], [float(u) + 1.0, 1.0], [float(u) - 1.0, -1.0]):
        z_next, u_cmd, m_next = STEP(z, x, r, m)
        assert np.isfinite(float(u_cmd)) and np.all(np.isfinite(np.asarray(z_next)))
        assert -1.0 <= float(m_next[1]) <= 1.0  # the detector's s: sat((v - p) / width)


STEP = CTRL.step_function(1e-3)
