"""Plants (1), (31), (35), (36)-(37) and their linearisation."""

import casadi as ca
import numpy as np
import pytest

import hysfuzz
from hysfuzz import BacklashLike, ParameterError, Plant


def _pendulum_rhs(x, w, g0=9.8, mc=1.0, m=0.1, l=0.5):
    """(35), transcribed independently in numpy."""
    x1, x2 = x
    den = l * (4 / 3 - m * np.cos(x1) ** 2 / (mc + m))
    f = (g0 * np.sin(x1) - m * x2**2 * np.cos(x1) * np.sin(x1) / (mc + m)) / den
    return np.array([x2, f + np.cos(x1) / (mc + m) / den * w])


def test_example2_linearisation_at_origin_matches_finite_differences_and_hand_values():
    plant = hysfuzz.examples.example2().plant
    sys = plant.linearize([0.0, 0.0], w0=0.0)
    A, B = np.asarray(sys.A), np.asarray(sys.B)
    h = 1e-6
    A_fd = np.column_stack([(_pendulum_rhs(h * e, 0.0) - _pendulum_rhs(-h * e, 0.0)) / (2 * h) for e in np.eye(2)])
    B_fd = (_pendulum_rhs(np.zeros(2), h) - _pendulum_rhs(np.zeros(2), -h)) / (2 * h)
    np.testing.assert_allclose(A, A_fd, atol=1e-7)
    np.testing.assert_allclose(B[:, 0], B_fd, atol=1e-7)
    den = 0.5 * (4 / 3 - 0.1 / 1.1)
    assert A[1, 0] == pytest.approx(9.8 / den)  # unstable upright pendulum: pole +sqrt(g/den)
    assert B[1, 0] == pytest.approx(1 / 1.1 / den)
    assert np.max(np.real(sys.poles())) == pytest.approx(np.sqrt(9.8 / den))
    assert np.asarray(sys.C).tolist() == [[1.0, 0.0]]


def test_linearisation_with_input_u_scales_by_the_hysteresis_slope():
    plant = hysfuzz.examples.example2().plant
    Bw = np.asarray(plant.linearize(input="w").B)
    Bu = np.asarray(plant.linearize(input="u").B)
    np.testing.assert_allclose(Bu, Bw * 3.1635)


def test_example1_rhs_is_equation_31():
    plant = hysfuzz.examples.example1().plant
    x, w = np.array([0.4, -0.7]), 1.3
    expected = [x[1], (1 - np.exp(-x[1])) / (1 + np.exp(-x[1])) + (2 + np.sin(x[0] * x[1])) * w]
    np.testing.assert_allclose(np.asarray(plant.rhs(x, w, 0.0)).ravel(), expected, rtol=1e-14)


def test_example3_rhs_is_equations_36_37_with_the_smoothed_sign():
    sc = hysfuzz.examples.example3(friction_eps=1e-3)
    x, w, t = np.array([0.3, 0.2]), 0.8, 1.1
    mr = 5 + 4 * np.sin(t)
    J = 1.33 * mr * 0.25**2
    dist = -(np.tanh(0.2 / 1e-3) * 1.5 + 0.3 * 0.2) / J
    expected = [0.2, -(2 * 0.2 + mr * 9.8 * 0.25 * np.cos(0.3)) / J + w / J + dist]
    np.testing.assert_allclose(np.asarray(sc.plant.rhs(x, w, t)).ravel(), expected, rtol=1e-13)
    exact = hysfuzz.examples.example3(friction_eps=0.0)
    dist0 = -(1.5 + 0.3 * 0.2) / J
    expected0 = [0.2, -(2 * 0.2 + mr * 9.8 * 0.25 * np.cos(0.3)) / J + w / J + dist0]
    np.testing.assert_allclose(np.asarray(exact.plant.rhs(x, w, t)).ravel(), expected0, rtol=1e-13)


def test_plant_validation():
    hy = BacklashLike(1, 0.345, 3.1635)
    with pytest.raises(ParameterError, match="n must be a positive integer"):
        Plant(0, lambda x, t: 0, lambda x, t: 1, hy)
    with pytest.raises(ParameterError, match="hysteresis"):
        Plant(2, lambda x, t: 0, lambda x, t: 1, None)
    with pytest.raises(ParameterError, match="F must build"):
        Plant(2, lambda x, t: float(x[0]), lambda x, t: 1, hy)  # a numeric-only callable
    with pytest.raises(ParameterError, match="F must be scalar"):
        Plant(2, lambda x, t: ca.vertcat(x[0], x[1]), lambda x, t: 1, hy)
    with pytest.raises(ParameterError, match="g must be scalar"):
        Plant(2, lambda x, t: 0, lambda x, t: ca.vertcat(1, 2), hy)
    p = Plant(2, lambda x, t: 0, lambda x, t: 1, hy)
    with pytest.raises(ParameterError, match="x0 must have length 2"):
        p.check_state([1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="x0 must be finite"):
        p.check_state([1.0, np.nan])
