"""Design numerics at extreme gains and weights (#13 item 4): residual and conditioning of (28), poles."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hysfuzz import design as dz
from hysfuzz.design import lyapunov as dz_lyapunov
from hysfuzz.errors import DesignError


def exact_P_2x2(k1: float, k2: float, q: float) -> np.ndarray:
    """Closed form of (28) for Lambda = [[0, 1], [-k2, -k1]], Q = q I (solve the three scalar equations)."""
    p12 = q / (2 * k2)
    p22 = (p12 + q / 2) / k1
    p11 = k1 * p12 + k2 * p22
    return np.array([[p11, p12], [p12, p22]])


@pytest.mark.parametrize("k1, k2, q", [(10, 1, 50), (3, 2, 1), (100, 1, 50), (1e3, 1, 7), (1e4, 1e4, 50),
                                       (10, 1, 1e300), (10, 1, 1e-300)])
def test_P_matches_the_closed_form(k1, k2, q):
    P = dz.lyapunov_P([k1, k2], q)
    np.testing.assert_allclose(P, exact_P_2x2(k1, k2, q), rtol=1e-9)


def test_paper_P_to_rounding():
    np.testing.assert_allclose(dz.lyapunov_P([10, 1], 50), [[255, 25], [25, 5]], rtol=1e-13)


@pytest.mark.parametrize("k", [[1e8, 1], [1e10, 1], [1e-300, 1e-300]])
def test_ill_conditioned_k_is_refused_not_printed_wrong(k):
    # the solver's P for k = [1e8, 1] is about 33 % off the closed form: it must not be returned
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DesignError, match="ill-conditioned.*scale"):
            dz.design(k, 50)


def test_the_solver_really_is_wrong_where_refused():
    # the check above refuses a real failure: the raw solver result is far from the closed form
    P = dz_lyapunov._lyap(dz.companion([1e8, 1]), 50 * np.eye(2))
    assert abs(P[0, 0] / exact_P_2x2(1e8, 1, 50)[0, 0] - 1) > 0.1


def test_condition_number_of_the_paper_design():
    # eigenvalues of the operator are lambda_i + lambda_j: -0.202, -10, -19.8; the 2-norm condition is 103.3
    assert dz.lyapunov_condition([10, 1]) == pytest.approx(103.296, rel=1e-4)
    assert dz.lyapunov_condition([1e8, 1]) > 1e15


def test_huge_Q_is_refused_with_a_scaling_hint():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DesignError, match="ill-conditioned.*scale Q"):
            dz.design([10, 1], 1e308)


def test_poles_of_widely_spread_polynomial():
    # s^2 + 1e10 s + 1 = (s - p1)(s - p2), p1 p2 = 1, p1 + p2 = -1e10: p = -1e10 and -1e-10 (to 1e-20 relative)
    p = dz.error_poles([1e10, 1])
    np.testing.assert_allclose(np.sort(p.real), [-1e10, -1e-10], rtol=1e-12)
    assert np.all(p.imag == 0)
    assert dz.is_hurwitz([1e10, 1])
    # exact pair of a complex case: s^2 + 2 s + 5 = (s + 1)^2 + 4
    np.testing.assert_allclose(dz.error_poles([2, 5]), [-1 - 2j, -1 + 2j], rtol=1e-14)


def test_tiny_gains_give_no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = dz.error_poles([1e-300, 1e-300])
        # roots of s^2 + 1e-300 s + 1e-300: -5e-301 +- 1e-150 j
        np.testing.assert_allclose(p, [-5e-301 - 1e-150j, -5e-301 + 1e-150j], rtol=1e-12)
        d = dz.design([1e-300, 1e-300], strict=False)
        assert d.P is None and not d.P_positive_definite


def test_residual_check_fails_for_a_wrong_P():
    L = dz.companion([10, 1])
    Q = 50 * np.eye(2)
    assert dz_lyapunov._residual(L, np.array([[255.0, 25.0], [25.0, 5.0]]), Q) == 0.0
    # P one percent off in p22: residual ||[[0, -0.05], [-0.05, -1]]|| / ||Q|| = 0.0142
    assert dz_lyapunov._residual(L, np.array([[255.0, 25.0], [25.0, 5.05]]), Q) == pytest.approx(
        np.linalg.norm([[0, -0.05], [-0.05, -1.0]]) / np.linalg.norm(Q), rel=1e-12)


def test_check_lyapunov_with_and_without_Q():
    P = np.array([[255.0, 25.0], [25.0, 5.0]])
    np.testing.assert_array_equal(dz.check_lyapunov([10, 1], P, 50.0), P)
    dz.check_lyapunov([10, 1], P)  # negative definite: solves (28) for Q = 50 I
    with pytest.raises(DesignError, match="relative residual"):
        dz.check_lyapunov([1, 10], P, 50.0)
    # Lambda(k = [1, 10])^T P + P Lambda has eigenvalues (from the closed form) -572.6 and +94.5
    with pytest.raises(DesignError, match=r"negative definite but has the eigenvalue \+94\.5"):
        dz.check_lyapunov([1, 10], P)


# ------------------------------------------------------------------------------ through `hysfuzz design`
@pytest.mark.parametrize("args, fragments", [
    (["--k", "1e8", "1"], ["ill-conditioned", "scale"]),
    (["--k", "1e10", "1"], ["ill-conditioned", "-1e+10", "-1e-10"]),  # the true poles, not "[0]"
    (["--k", "10", "1", "--q", "1e308"], ["ill-conditioned", "scale Q"]),
    (["--k", "1e-300", "1e-300"], ["ill-conditioned"]),
])
def test_cli_refuses_ill_conditioned_designs_in_one_line(args, fragments):
    from cli_helpers import assert_cli_error

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy/scipy warning would fail the test
        line = assert_cli_error(["design", *args], *fragments)
    assert "Hurwitz" not in line
