"""Actuator limits (hysfuzz.controllers.limits): saturation and rate honoured in both modes, by both controllers."""

import math

import numpy as np
import pytest

import hysfuzz
from hysfuzz.controllers.limits import ActuatorLimits
from hysfuzz.errors import ParameterError

T = 2.0


@pytest.fixture(scope="module")
def ex1():
    return hysfuzz.examples.example1(u_max=math.inf)


@pytest.mark.parametrize("mode", ["sampled", "continuous"])
@pytest.mark.parametrize("ctrl", ["iafc", "abc"])
def test_saturation_honoured(ex1, mode, ctrl):
    free = hysfuzz.simulate(ex1, ctrl, mode=mode, T=T)
    u_max = 0.5 * float(np.max(np.abs(free.u)))  # half the unbounded peak: the bound is reached
    res = hysfuzz.simulate(ex1.replace(u_max=u_max), ctrl, mode=mode, T=T)
    tol = 1e-12 if mode == "sampled" else 1e-6  # continuous: the actuator state, to CVODES' tolerance
    assert np.max(np.abs(res.u)) <= u_max * (1 + tol)
    assert np.max(np.abs(res.u)) >= 0.99 * u_max  # it did saturate
    assert res.settings["limits"]["u_max"] == u_max


@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_rate_limit_honoured(ex1, mode):
    free = hysfuzz.simulate(ex1, "abc", mode=mode, T=T)
    du_max = 0.7 * float(np.max(np.abs(np.diff(free.u) / np.diff(free.t))))  # below the unbounded peak rate
    res = hysfuzz.simulate(ex1.replace(du_max=du_max), "abc", mode=mode, T=T)
    du = np.diff(res.u) / np.diff(res.t)
    assert np.max(np.abs(du)) <= du_max * (1 + 1e-6)
    assert np.max(np.abs(du)) >= 0.99 * du_max


@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_inf_restores_the_unbounded_run_exactly(mode):
    sc = hysfuzz.examples.example1(u_max=math.inf)
    assert sc.limits is None
    a = hysfuzz.simulate(sc, "iafc", mode=mode, T=1.0)
    b = hysfuzz.simulate(hysfuzz.examples.example1(u_max=10.0).replace(u_max=float("inf")), "iafc", mode=mode,
                         T=1.0)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    # and a bound that is reached changes the run (the comparison above can fail)
    c = hysfuzz.simulate(sc.replace(u_max=1.0), "iafc", mode=mode, T=1.0)
    assert not np.array_equal(a.x, c.x)


def test_applied_input_equals_command_rate_when_not_clamped():
    """IAFC.rate_with_input at u = law(...) is (27) itself: the 'applied' rule changes nothing while u is inside."""
    import casadi as ca
    ctrl = hysfuzz.examples.example1().controller("iafc")
    x, z, r, s = ctrl._symbols()
    u = ctrl.law(x, z, r, s)
    f = ca.Function("d", [x, z, r, s], [ctrl.rate(x, z, r, s) - ctrl.rate_with_input(x, z, r, s, u)])
    rng = np.random.default_rng(1)
    val = f(rng.normal(size=2), rng.uniform(0.2, 1, ctrl.n_states), rng.normal(size=3), 1.0)
    assert float(np.max(np.abs(np.asarray(val)))) < 1e-9


@pytest.mark.parametrize("rule", ["command", "freeze"])
def test_adaptation_rules_differ_from_applied(ex1, rule):
    sc = ex1.replace(u_max=3.0)
    a = hysfuzz.simulate(sc, "iafc", mode="sampled", T=T)
    b = hysfuzz.simulate(sc.replace(adaptation_when_saturated=rule), "iafc", mode="sampled", T=T)
    assert not np.array_equal(a.z, b.z)
    if rule == "freeze":  # no adaptation on the samples where the command was clamped
        clamped = np.abs(b.u) >= 3.0
        assert clamped.sum() > 10
        dz = np.abs(np.diff(b.z, axis=0)).max(axis=1)
        assert np.all(dz[clamped[:-1]] == 0.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "ten"])
def test_bad_limits_are_refused(bad):
    with pytest.raises(ParameterError, match="u_max"):
        ActuatorLimits(u_max=bad)
    with pytest.raises(ParameterError, match="du_max"):
        hysfuzz.examples.example1().replace(du_max=bad)


def test_bad_rule_and_u0_outside_the_bound():
    with pytest.raises(ParameterError, match="adaptation"):
        ActuatorLimits(adaptation="stop")
    with pytest.raises(ParameterError, match="u0"):
        hysfuzz.examples.example1().replace(u_max=1.0, u0=2.0)
