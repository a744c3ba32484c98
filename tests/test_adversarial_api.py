"""Adversarial cases of the Python API (#13 item 6): each is refused with one clear ParameterError, or works."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz import _validate, examples
from hysfuzz.controllers.backstepping import AdaptiveBackstepping
from hysfuzz.controllers.iafc import Projection
from hysfuzz.errors import ParameterError
from hysfuzz.fuzzy import FuzzyBasis
from hysfuzz.hysteresis import BacklashLike
from hysfuzz.hysteresis.base import check_substeps
from hysfuzz.scenario import Scenario

SC = examples.example1()


def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg and "Traceback" not in msg and len(msg) < 600, msg
    return msg


@pytest.mark.parametrize("a", [np.nan, np.inf, -np.inf, "1", True])
def test_example1_refuses_bad_a(a):
    with pytest.raises(ParameterError, match="a must be") as info:
        examples.example1(a=a)
    _one_line(info)


@pytest.mark.parametrize("g_v", [np.nan, "9.8", True])
def test_example3_refuses_bad_gravity(g_v):
    with pytest.raises(ParameterError, match="g_v must be"):
        examples.example3(g_v=g_v)


def test_example1_still_takes_a_symbol_for_parametric_builds():
    sc = examples.example1(a=ca.SX.sym("a"))
    assert sc.plant.has_free_symbols


def test_projection_feasibility():
    with pytest.raises(ParameterError, match=r"eps=1 > M_g=0\.5.*empty") as info:
        Projection(eps=1, M_g=0.5)
    _one_line(info)
    Projection(eps=0.5, M_g=0.5)  # one set: feasible at the boundary
    # 9 rules of example 1's g-basis: eps * sqrt(9) = 0.3 > 0.25 is infeasible, 0.3 <= 0.3 is fine
    with pytest.raises(ParameterError, match=r"infeasible for g-hat's 9 sets.*0\.3 > M_g"):
        SC.controller("iafc").replace(projection=Projection(eps=0.1, M_g=0.25))
    SC.controller("iafc").replace(projection=Projection(eps=0.1, M_g=0.3))


def test_flat_centre_list_is_refused():
    with pytest.raises(ParameterError, match=r"one list of centres per input, e\.g\. \[\[1\.0, 2\.0\]\]") as info:
        FuzzyBasis([1.0, 2.0])
    _one_line(info)
    with pytest.raises(ParameterError, match=r"centres\[1\] must be a list"):
        FuzzyBasis([[1.0, 2.0], 3.0])
    assert FuzzyBasis([[1.0, 2.0]]).n_inputs == 1


@pytest.mark.parametrize("w", [1e-160, 1e-155, 1e-300])
def test_underflowing_widths_are_refused(w):
    with pytest.raises(ParameterError, match="too small") as info:
        FuzzyBasis([[0.0, 1.0, 2.0]], widths=w)
    _one_line(info)
    with pytest.raises(ParameterError, match="too small"):
        FuzzyBasis([[0.0]], widths=w)  # a single set: 2 w^2 underflows to 0, 0/0 in the exponent


def test_narrow_widths_that_are_accepted_give_no_nan():
    # the smallest accepted width for a span of 2: span / sqrt(max / 10) = 4.72e-154
    b = FuzzyBasis([[0.0, 1.0, 2.0]], widths=1e-153)
    x = np.array([[0.0], [0.5], [0.7], [1.0], [5.0], [-1e300]])
    v = b(x)
    assert np.all(np.isfinite(v))
    np.testing.assert_allclose(v.sum(axis=1), 1.0)
    # one-hot at the nearest centre; exactly half-half at the midpoint 0.5
    np.testing.assert_array_equal(v[[0, 2, 3, 4, 5]], [[1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 0]])
    np.testing.assert_array_equal(v[1], [0.5, 0.5, 0])


def test_integer_validation():
    assert _validate.positive_integer("substeps", np.int64(4)) == 4
    assert check_substeps(np.int64(4)) == 4
    for bad in (True, False, 0, -1, 2.0, "4", None):
        with pytest.raises(ParameterError, match="must be a positive integer"):
            _validate.positive_integer("max_num_steps", bad)


@pytest.mark.parametrize("T", ["2", True, b"2", np.bool_(True)])
def test_horizon_refuses_strings_and_bools(T):
    with pytest.raises(ParameterError, match=r"T must be a real number") as info:
        SC.replace(T=T)
    _one_line(info)
    with pytest.raises(ParameterError, match=r"T must be a real number"):
        _validate.horizon("T", T)
    with pytest.raises(ParameterError, match=r"T must be a real number"):
        h.simulate(SC, T=T, mode="sampled")


def _plant(g):
    return h.Plant(2, F=lambda x, t: 0.0 * x[0], g=g, hysteresis=BacklashLike(1.0, 0.345, 3.1635))


def test_negative_gain_is_refused_when_the_scenario_is_built():
    with pytest.raises(ParameterError, match=r"g\(x, t\) = -2 <= 0 .*Assumption 1") as info:
        SC.replace(plant=_plant(lambda x, t: -2.0 + 0 * x[0]))
    _one_line(info)


def test_gain_changing_sign_on_the_bases_span_is_refused():
    # g = 1 - x1 / 5 is positive at x0 = [0.3, 0] but negative for x1 > 5, inside the f-basis span [-10, 10]
    with pytest.raises(ParameterError, match=r"changes sign on the region of interest.*x = \[") as info:
        SC.replace(plant=_plant(lambda x, t: 1.0 - x[0] / 5.0))
    _one_line(info)
    # g changing sign only in time is caught through the t grid on [0, T]: 1 + 2 sin(t) < 0 for t in (3.67, 5.76)
    with pytest.raises(ParameterError, match="changes sign"):
        SC.replace(plant=_plant(lambda x, t: 1.0 + 2.0 * ca.sin(t) + 0 * x[0]))
    # ... but not when the horizon ends before: T = 3
    SC.replace(plant=_plant(lambda x, t: 1.0 + 2.0 * ca.sin(t) + 0 * x[0]), T=3.0)


def test_gain_not_finite_is_refused():
    with pytest.raises(ParameterError, match="not finite"):
        SC.replace(plant=_plant(lambda x, t: 1.0 / x[0] ** 2))  # > 0 but inf at x1 = 0, a grid point


def test_the_wrong_signed_plant_can_be_studied_on_purpose():
    sc = SC.replace(plant=_plant(lambda x, t: -2.0 + 0 * x[0]), check_gain_sign=False)
    assert isinstance(sc, Scenario) and not sc.check_gain_sign


def test_paper_examples_satisfy_assumption1():
    for name in ("example1", "example2", "example3"):
        examples.get(name)  # built, so checked


def test_abc_regressor_returning_a_list():
    with pytest.raises(ParameterError, match=r"phi must return a CasADi column: use casadi\.vertcat") as info:
        AdaptiveBackstepping(2, lambda x: [x[0], x[1]], 5.0, gamma=1.0, Gamma=1.0, eta=1.0)
    msg = _one_line(info)
    assert "SWIG" not in msg and "overload" not in msg
    AdaptiveBackstepping(2, lambda x: ca.vertcat(x[0], x[1]), 5.0, gamma=1.0, Gamma=1.0, eta=1.0)


def test_abc_regressor_raising_gives_one_line():
    def phi(x):
        raise RuntimeError("first line\nsecond line\nthird")

    with pytest.raises(ParameterError, match="phi must build a CasADi column") as info:
        AdaptiveBackstepping(2, phi, 5.0, gamma=1.0, Gamma=1.0, eta=1.0)
    assert "first line" in _one_line(info)
