"""Tests of hysfuzz.fuzzy: Gaussian memberships and grid fuzzy basis functions, paper (16)-(19)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from hysfuzz.errors import ParameterError
from hysfuzz.fuzzy import FuzzyApproximator, FuzzyBasis, gaussian

F_CENTRES = [-10, -5, 0, 5, 10]  # example 1, (32)
G_CENTRES = [1, 1.5, 3]  # example 1, (33)


def _random_basis(rng: np.random.Generator, n: int) -> FuzzyBasis:
    centres = [np.sort(rng.uniform(-5, 5, size=rng.integers(1, 6))) for _ in range(n)]
    centres = [np.unique(c) for c in centres]
    widths = rng.uniform(0.3, 3.0, size=n)
    return FuzzyBasis(centres, widths)


def test_gaussian_numpy_and_casadi():
    x = np.array([-1.0, 0.0, 0.5, 2.0])
    expected = np.exp(-((x - 0.5) ** 2) / (2 * 0.7**2))
    np.testing.assert_allclose(gaussian(x, 0.5, 0.7), expected, rtol=1e-15)
    assert gaussian(0.5, 0.5) == 1.0
    xs = ca.SX.sym("x")
    f = ca.Function("g", [xs], [gaussian(xs, 0.5, 0.7)])
    for xv, ev in zip(x, expected, strict=True):
        assert float(f(xv)) == pytest.approx(ev, rel=1e-14)
    xm = ca.MX.sym("x")
    assert float(ca.Function("g", [xm], [gaussian(xm, 0.0)])(1.0)) == pytest.approx(
        math.exp(-0.5)
    )


def test_gaussian_rejects_bad_width():
    with pytest.raises(ParameterError, match="width"):
        gaussian(0.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match="width"):
        gaussian(ca.SX.sym("x"), 0.0, -1.0)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_basis_nonnegative_sums_to_one(n):
    rng = np.random.default_rng(100 + n)
    for _ in range(5):
        b = _random_basis(rng, n)
        x = rng.uniform(-8, 8, size=(50, n))
        xi = b(x)
        assert xi.shape == (50, b.size)
        assert np.all(xi >= 0)
        np.testing.assert_allclose(xi.sum(axis=1), 1.0, rtol=0, atol=1e-13)
        np.testing.assert_allclose(b(x[3]), xi[3], rtol=1e-15)


def test_basis_matches_definition_17():
    rng = np.random.default_rng(7)
    b = FuzzyBasis([F_CENTRES, G_CENTRES], widths=[1.0, 0.8])
    for x in rng.uniform(-6, 6, size=(10, 2)):
        num = np.array([
            gaussian(x[0], c1, 1.0) * gaussian(x[1], c2, 0.8)
            for c1, c2 in b.rule_centres
        ])
        np.testing.assert_allclose(b(x), num / num.sum(), rtol=1e-12)


def test_one_input_hand_computation():
    b = FuzzyBasis([[-1, 0, 1]], widths=1.0)
    # mu_j(0.3) = exp(-(0.3 - c_j)^2 / 2) for c_j = -1, 0, 1
    m = [math.exp(-(1.3**2) / 2), math.exp(-(0.3**2) / 2), math.exp(-(0.7**2) / 2)]
    s = sum(m)
    expected = [m[0] / s, m[1] / s, m[2] / s]
    np.testing.assert_allclose(b([0.3]), expected, rtol=1e-14)
    np.testing.assert_allclose(b(0.3), expected, rtol=1e-14)
    # the same numbers, worked out by hand (exp(-0.845), exp(-0.045), exp(-0.245), normalised)
    np.testing.assert_allclose(b([0.3]), [0.198112, 0.440905, 0.360983], atol=1e-6)


def test_rule_order_is_c_order():
    b = FuzzyBasis([F_CENTRES, G_CENTRES])
    rc = b.rule_centres
    assert rc.shape == (15, 2)
    for flat, idx in enumerate(np.ndindex(5, 3)):
        assert tuple(rc[flat]) == (F_CENTRES[idx[0]], G_CENTRES[idx[1]])
    # at a rule centre far from the others, that rule dominates
    b2 = FuzzyBasis([F_CENTRES, F_CENTRES])
    assert int(np.argmax(b2([-5.0, 10.0]))) == np.ravel_multi_index((1, 4), (5, 5))


def test_example1_sizes():
    bf = FuzzyBasis([F_CENTRES, F_CENTRES])
    bg = FuzzyBasis([G_CENTRES, G_CENTRES], name="eta")
    assert bf.size == 25 and bg.size == 9
    assert bf.n_inputs == bg.n_inputs == 2
    assert bf.shape == (5, 5)
    np.testing.assert_array_equal(bf.widths, [1.0, 1.0])
    assert isinstance(bf.centres, tuple) and len(bf.centres) == 2
    assert "size=25" in repr(bf)
    assert bg.function.name() == "eta"


@pytest.mark.parametrize("n", [1, 2, 3])
def test_casadi_function_matches_numpy(n):
    rng = np.random.default_rng(200 + n)
    b = _random_basis(rng, n)
    f = b.function
    assert f.size1_out(0) == b.size and f.size2_out(0) == 1
    for x in rng.uniform(-8, 8, size=(20, n)):
        np.testing.assert_allclose(np.array(f(x)).ravel(), b(x), rtol=1e-12, atol=1e-15)
    xm = ca.MX.sym("x", n)
    fm = ca.Function("fm", [xm], [b.symbolic(xm)])
    x = rng.uniform(-3, 3, size=n)
    np.testing.assert_allclose(np.array(fm(x)).ravel(), b(x), rtol=1e-12, atol=1e-15)


def test_casadi_jacobian_matches_finite_differences():
    b = FuzzyBasis([F_CENTRES, G_CENTRES], widths=[2.0, 0.7])
    x = ca.SX.sym("x", 2)
    J = ca.Function("J", [x], [ca.jacobian(b.symbolic(x), x)])
    x0 = np.array([1.3, 0.4])
    h = 1e-6
    fd = np.column_stack([(b(x0 + h * e) - b(x0 - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(np.array(J(x0)), fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("far", [1e3, -1e6, 1e150, -1e150])
def test_far_outside_points_finite(far):
    b = FuzzyBasis([F_CENTRES, G_CENTRES])
    for x in ([far, 0.0], [0.0, far], [far, far]):
        xi = b(x)
        assert np.all(np.isfinite(xi))
        assert xi.sum() == pytest.approx(1.0, abs=1e-12)
        xs = np.array(b.function(x)).ravel()
        assert np.all(np.isfinite(xs))
        assert xs.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(xs, xi, atol=1e-12)
    # the nearest centre (the extreme one on that side) takes everything
    xi = b([far, far])
    idx = (4 if far > 0 else 0, 2 if far > 0 else 0)
    assert xi[np.ravel_multi_index(idx, (5, 3))] == pytest.approx(1.0)


def test_approximator_numpy_and_casadi():
    rng = np.random.default_rng(3)
    b = FuzzyBasis([F_CENTRES, F_CENTRES])
    theta = rng.uniform(0, 1, size=25)
    fh = FuzzyApproximator(b, theta)
    x = rng.uniform(-10, 10, size=(7, 2))
    np.testing.assert_allclose(fh(x), b(x) @ theta, rtol=1e-14)
    assert isinstance(fh(x[0]), float)
    theta2 = rng.uniform(0, 1, size=25)
    assert fh(x[0], theta2) == pytest.approx(b(x[0]) @ theta2)
    xs = ca.SX.sym("x", 2)
    ts = ca.SX.sym("theta", 25)
    f = ca.Function("f", [xs, ts], [fh.symbolic(xs, ts)])
    assert float(f(x[0], theta2)) == pytest.approx(b(x[0]) @ theta2, rel=1e-12)
    f0 = ca.Function("f0", [xs], [fh.symbolic(xs)])
    assert float(f0(x[0])) == pytest.approx(fh(x[0]), rel=1e-12)
    np.testing.assert_array_equal(fh.theta, theta)
    assert fh.size == 25 and fh.basis is b


def test_approximator_validation():
    b = FuzzyBasis([F_CENTRES, F_CENTRES])
    with pytest.raises(ParameterError, match=r"theta must have length 25 \(got 24\)"):
        FuzzyApproximator(b, np.zeros(24))
    fh = FuzzyApproximator(b)
    with pytest.raises(ParameterError, match="theta must be given"):
        fh([0.0, 0.0])
    with pytest.raises(ParameterError, match=r"theta must have length 25 \(got 9\)"):
        fh([0.0, 0.0], np.zeros(9))
    with pytest.raises(ParameterError, match="theta must be finite"):
        fh([0.0, 0.0], np.full(25, np.nan))
    with pytest.raises(ParameterError, match="theta must have length 25"):
        fh.symbolic(ca.SX.sym("x", 2), ca.SX.sym("t", 24))
    with pytest.raises(ParameterError, match="basis"):
        FuzzyApproximator([F_CENTRES], np.zeros(5))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"centres": []}, "centres"),
        ({"centres": "abc"}, "centres"),
        ({"centres": [[]]}, r"centres\[0\] must be non-empty"),
        ({"centres": [[0, 1], [1, np.inf]]}, r"centres\[1\] must be finite"),
        ({"centres": [[0, 0, 1]]}, r"centres\[0\] must be strictly increasing"),
        ({"centres": [[1, 0]]}, r"centres\[0\] must be strictly increasing"),
        ({"centres": [[0, 1]], "widths": 0.0}, "widths must be finite and > 0"),
        ({"centres": [[0, 1]], "widths": -1.0}, "widths must be finite and > 0"),
        ({"centres": [[0, 1]], "widths": np.nan}, "widths must be finite and > 0"),
        ({"centres": [[0, 1], [0, 1]], "widths": [1.0]}, "widths must be a scalar or have one"),
        ({"centres": [[0, 1]], "widths": "wide"}, "widths"),
        ({"centres": [[0, 1]], "name": "1bad name"}, "name must be a valid identifier"),
    ],
)
def test_basis_validation(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        FuzzyBasis(**kwargs)


def test_call_shape_validation():
    b = FuzzyBasis([F_CENTRES, F_CENTRES])
    for bad in ([1.0, 2.0, 3.0], np.zeros((4, 3)), np.zeros((2, 2, 2)), 1.0):
        with pytest.raises(ParameterError, match=r"x must have shape \(2,\) or \(N, 2\)"):
            b(bad)
    with pytest.raises(ParameterError, match="x must be"):
        b(["a", "b"])
    with pytest.raises(ParameterError, match="x must be a vector with 2 elements"):
        b.symbolic(ca.SX.sym("x", 3))
    with pytest.raises(ParameterError, match="casadi SX or MX"):
        b.symbolic(np.zeros(2))


def test_value_key_survives_the_split_into_a_package():
    # hysfuzz.fuzzy became a package (#17); the value key hashes the class's module path, which must stay the public
    # hysfuzz.fuzzy so that keys (caches, stores) do not change. The hash is the one of the single-module version.
    b = FuzzyBasis([[-1, 0, 1], [0, 2]], [0.5, [1, 2]])
    assert FuzzyBasis.__module__ == "hysfuzz.fuzzy"
    assert b.key == "87047c59aeec740734ce2ac631ed0ab5efbc379b2c24452dc581a8b8d10a018f"
