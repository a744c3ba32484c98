"""Tests of hysfuzz.design: Lambda (22), P of (28), poles of (15), with python-control."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from hysfuzz.design import (
    Design,
    as_Q,
    check_hurwitz,
    check_positive_definite,
    companion,
    design,
    error_poles,
    error_polynomial,
    feedback_gains,
    format_polynomial,
    gains_from_poles,
    is_hurwitz,
    linear_analysis,
    lyapunov_P,
)
from hysfuzz.errors import DesignError, ParameterError

PAPER_P = np.array([[255.0, 25.0], [25.0, 5.0]])


def test_paper_example1_P_and_poles():
    k = [10, 1]
    P = lyapunov_P(k, 50.0)
    np.testing.assert_allclose(P, PAPER_P, rtol=0, atol=1e-10)
    L = companion(k)
    np.testing.assert_array_equal(L, [[0, 1], [-1, -10]])
    np.testing.assert_allclose(L.T @ P + P @ L, -50 * np.eye(2), atol=1e-10)
    # s^2 + 10 s + 1 = 0  ->  s = (-10 +- sqrt(100 - 4)) / 2
    expected = sorted([(-10 - math.sqrt(96)) / 2, (-10 + math.sqrt(96)) / 2])
    np.testing.assert_allclose(error_poles(k), expected, rtol=1e-12)
    np.testing.assert_array_equal(error_polynomial(k), [1, 10, 1])
    assert is_hurwitz(k)


def test_feedback_gains_give_error_dynamics():
    k = [10, 1]
    fb = feedback_gains(k)
    np.testing.assert_array_equal(fb, [1, 10])
    np.testing.assert_array_equal(companion(k)[-1], -fb)
    # e'' = -(k1 e' + k2 e)  <=>  e' = Lambda e
    e = np.array([0.3, -0.7])
    assert (companion(k) @ e)[-1] == pytest.approx(-(10 * e[1] + 1 * e[0]))
    assert fb @ e == pytest.approx(1 * e[0] + 10 * e[1])


def test_other_reading_of_k_does_not_give_paper_P():
    # The other reading, Lambda's last row [-k1, -k2] = [-10, -1]: the error polynomial is
    # s^2 + s + 10, i.e. our companion of k = [1, 10] (the order swapped).
    L_other = np.array([[0.0, 1.0], [-10.0, -1.0]])
    np.testing.assert_array_equal(companion([1, 10]), L_other)
    P_other = lyapunov_P([1, 10], 50.0)
    np.testing.assert_allclose(L_other.T @ P_other + P_other @ L_other, -50 * np.eye(2), atol=1e-9)
    np.testing.assert_allclose(P_other, [[277.5, 2.5], [2.5, 27.5]], atol=1e-9)
    assert not np.allclose(P_other, PAPER_P, atol=1.0)
    # and with that reading the paper's P does not solve (28) for any Q = q I
    R = L_other.T @ PAPER_P + PAPER_P @ L_other
    assert abs(R[0, 1]) > 100


@pytest.mark.parametrize("n", [3, 4])
def test_lyapunov_residual_random_hurwitz(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        poles = -rng.uniform(0.5, 5.0, size=n)
        k = np.real(np.poly(poles))[1:]
        A = rng.normal(size=(n, n))
        Q = A @ A.T + n * np.eye(n)
        P = lyapunov_P(k, Q)
        L = companion(k)
        assert np.max(np.abs(L.T @ P + P @ L + Q)) < 1e-8 * max(1.0, np.max(np.abs(P)))
        np.testing.assert_allclose(P, P.T, atol=0)
        assert np.all(np.linalg.eigvalsh(P) > 0)


def test_gains_from_poles():
    k = gains_from_poles([-1, -2, -3])
    np.testing.assert_allclose(k, [6, 11, 6], rtol=1e-12)  # (s+1)(s+2)(s+3)
    np.testing.assert_allclose(error_poles(k), [-3, -2, -1], rtol=1e-10)
    np.testing.assert_allclose(gains_from_poles([-1 + 2j, -1 - 2j]), [2, 5], rtol=1e-12)
    np.testing.assert_allclose(gains_from_poles([-1, -1]), [2, 1], rtol=1e-12)  # repeated
    np.testing.assert_allclose(gains_from_poles([-2, -2, -2]), np.poly([-2, -2, -2])[1:])
    np.testing.assert_allclose(gains_from_poles([-5]), [5])


def test_gains_from_poles_rejects_unpaired_complex():
    with pytest.raises(ParameterError, match="poles must come in complex-conjugate pairs"):
        gains_from_poles([-1 + 2j, -3])
    with pytest.raises(ParameterError, match="poles"):
        gains_from_poles([])
    with pytest.raises(ParameterError, match="poles must be finite"):
        gains_from_poles([-1, np.nan])


@pytest.mark.parametrize("k", [[-1, 1], [1, 0]])
def test_non_hurwitz_k(k):
    assert not is_hurwitz(k)
    with pytest.raises(DesignError, match=r"k = \[.*\] is not Hurwitz: the error polynomial s\^2"):
        check_hurwitz(k)
    with pytest.raises(DesignError, match="is not Hurwitz"):
        lyapunov_P(k)
    with pytest.raises(DesignError, match="k = "):
        design(k)
    d = design(k, strict=False)
    assert d.hurwitz is False and d.P is None and d.P_positive_definite is False
    assert json.loads(json.dumps(d.to_dict()))["P"] is None


def test_non_hurwitz_message():
    with pytest.raises(DesignError) as info:
        check_hurwitz([-1, 1])
    msg = str(info.value)
    assert msg.startswith("k = [-1, 1] is not Hurwitz: the error polynomial s^2 - s + 1 has poles")
    assert msg.endswith("with non-negative real part")


@pytest.mark.parametrize("k", [[], [np.nan, 1], [1, np.inf], "abc", [[1, 2], [3, 4]]])
def test_bad_k(k):
    with pytest.raises(ParameterError, match="k must"):
        companion(k)
    with pytest.raises(ParameterError, match="k must"):
        check_hurwitz(k)
    with pytest.raises(ParameterError, match="k must"):
        design(k)


def test_Q_validation():
    np.testing.assert_array_equal(as_Q(50, 2), 50 * np.eye(2))
    with pytest.raises(DesignError, match="Q must be symmetric"):
        lyapunov_P([10, 1], [[50, 1], [0, 50]])
    with pytest.raises(DesignError, match="Q must be positive definite"):
        lyapunov_P([10, 1], [[1, 0], [0, -1]])
    with pytest.raises(DesignError, match="Q must be positive definite"):
        lyapunov_P([10, 1], -50.0)
    with pytest.raises(DesignError, match=r"Q must have shape \(2, 2\)"):
        as_Q(np.eye(3), 2)
    with pytest.raises(ParameterError, match="Q must be finite"):
        as_Q(np.nan, 2)


def test_check_positive_definite():
    M = check_positive_definite("P", PAPER_P)
    np.testing.assert_array_equal(M, PAPER_P)
    with pytest.raises(DesignError, match="P must be positive definite"):
        check_positive_definite("P", [[1, 2], [2, 1]])
    with pytest.raises(DesignError, match="M must be a non-empty square matrix"):
        check_positive_definite("M", np.ones((2, 3)))
    with pytest.raises(DesignError, match="M must be finite"):
        check_positive_definite("M", [[1, 0], [0, np.nan]])


def test_design_dataclass_and_dict():
    d = design([10, 1], 50.0)
    assert isinstance(d, Design)
    assert d.hurwitz and d.P_positive_definite and d.n == 2
    np.testing.assert_allclose(d.P, PAPER_P, atol=1e-10)
    np.testing.assert_array_equal(d.b, [0, 1])
    with pytest.raises(AttributeError):
        d.k = np.array([1.0])  # type: ignore[misc]
    with pytest.raises(ValueError):
        d.P[0, 0] = 1.0  # read-only
    out = json.loads(json.dumps(d.to_dict()))
    assert {"k", "Lambda", "P", "Q", "poles", "hurwitz", "P_positive_definite"} <= set(out)
    assert out["k"] == [10.0, 1.0]
    np.testing.assert_allclose(out["P"], PAPER_P, atol=1e-10)
    assert out["Q"] == [[50.0, 0.0], [0.0, 50.0]]
    poles = np.sort_complex([complex(re, im) for re, im in out["poles"]])
    np.testing.assert_allclose(poles, np.sort_complex(np.roots([1, 10, 1])), rtol=1e-12)
    dc = design([2, 5])
    assert [p[1] for p in dc.to_dict()["poles"]] == pytest.approx([-2.0, 2.0])


def test_format_polynomial():
    assert format_polynomial([1, 10, 1]) == "s^2 + 10 s + 1"
    assert format_polynomial([1, -1, 1]) == "s^2 - s + 1"
    assert format_polynomial([1, 1, 0]) == "s^2 + s"
    assert format_polynomial([1, 0, -2.5, 1]) == "s^3 - 2.5 s + 1"


def test_linear_analysis():
    L = companion([10, 1])
    sys = control.ss(L, [[0], [1]], [[1, 0]], 0)
    a = linear_analysis(sys)
    assert a["stable"] is True and a["discrete"] is False
    np.testing.assert_allclose(a["poles"], sorted(np.roots([1, 10, 1])), rtol=1e-12)
    assert a["zeros"].size == 0
    assert a["dcgain"] == pytest.approx(1.0)
    assert linear_analysis(control.tf([1], [1, 0]))["stable"] is False
    with pytest.raises(ParameterError, match="sys must be a python-control LTI"):
        linear_analysis(np.eye(2))
