"""What a sweep reuses between runs (#18 item 3): deferred controllers and the kept checks cannot go stale.

Every cache here is keyed by the value of what the check depends on; each test replaces that value and shows
a fresh check, and shows that a check that failed fails again.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz import examples, scenario
from hysfuzz._cache import BoundedCache
from hysfuzz.controllers.backstepping import AdaptiveBackstepping
from hysfuzz.controllers.iafc import IAFC
from hysfuzz.design import lyapunov, poles
from hysfuzz.errors import DesignError, ParameterError
from hysfuzz.fuzzy import FuzzyBasis
from hysfuzz.hysteresis import BacklashLike
from hysfuzz.scenario import Deferred, Scenario


def _plant(g, n=2):
    return h.Plant(n, F=lambda x, t: 0.0 * x[0], g=g, hysteresis=BacklashLike(1.0, 0.345, 3.1635))


def _iafc(plant, centres=(-10.0, 0.0, 10.0)):
    b = FuzzyBasis([list(centres)] * plant.n)
    return IAFC.for_plant(plant, b, b, (10.0, 1.0), gamma1=35.0, gamma2=1.0, Q=50.0,
                          theta_f0=np.zeros(b.size), theta_g0=np.ones(b.size))


def _scenario(plant, controllers, **kw):
    return Scenario(name="t", plant=plant, reference=h.reference.sinusoid(0.5, 2.3), x0=[0.3, 0.0],
                    controllers=controllers, **kw)


# ------------------------------------------------------------------------------------- deferred controllers
def test_examples_build_the_abc_when_it_is_read_and_it_equals_the_eager_one():
    for name, make in (("example1", lambda p: examples._abc_example1(p)),
                       ("example2", lambda p: examples._abc_example2(p))):
        sc = examples.get(name)
        cell = sc.controllers._entries["abc"]
        assert isinstance(cell, Deferred) and not cell.built
        sc.controller("iafc")
        assert not cell.built  # a run of the IAFC does not build the ABC
        abc = sc.controller("abc")
        assert cell.built and isinstance(abc, AdaptiveBackstepping)
        assert abc.key == make(sc.plant).key  # the same value as built eagerly
        assert sc.controllers["abc"] is abc  # built once
        eager = sc.replace(controllers={"iafc": sc.controller("iafc"), "abc": make(sc.plant)})
        assert eager.key == sc.key and eager == sc


def test_the_value_key_and_the_mapping_read_every_deferred_controller():
    sc = examples.example1()
    assert set(sc.controllers) == {"iafc", "abc"} and len(sc.controllers) == 2 and "abc" in sc.controllers
    assert not sc.controllers._entries["abc"].built
    assert sc.key
    assert sc.controllers._entries["abc"].built
    assert isinstance(dict(examples.example1().controllers)["abc"], AdaptiveBackstepping)


def test_a_copy_shares_the_deferred_cell_but_checks_it_itself():
    sc = examples.example1()
    sc2 = sc.replace(T=5.0)
    assert sc2.controllers._entries["abc"] is sc.controllers._entries["abc"]
    assert sc2.controller("abc") is sc.controller("abc")
    # a copy onto a plant of another order refuses the (already built) deferred ABC when it is built
    p1 = _plant(lambda x, t: 2.0 + 0 * x[0], n=1)
    with pytest.raises(ParameterError, match=r"controllers\['iafc'\] is designed for order 2"):
        sc.replace(plant=p1, x0=[0.3])
    only_abc = sc.replace(controllers={"abc": sc.controllers._entries["abc"]})
    with pytest.raises(ParameterError, match=r"controllers\['abc'\] is designed for order 2 but the plant has order 1"):
        only_abc.replace(plant=p1, x0=[0.3])


def test_a_deferred_entry_that_is_not_a_controller_or_of_another_order_fails_at_every_read():
    plant = _plant(lambda x, t: 2.0 + 0 * x[0])
    def failing():
        raise DesignError("the factory failed")

    sc = _scenario(plant, {"iafc": _iafc(plant), "bad": Deferred(lambda: "no"), "fails": Deferred(failing),
                           "order1": Deferred(AdaptiveBackstepping, 1, lambda x: x[0], 5.0, gamma=1.0, Gamma=1.0,
                                              eta=1.0)})
    for _ in range(2):
        with pytest.raises(ParameterError, match=r"controllers\['bad'\] must be a Controller \(got str\)"):
            sc.controller("bad")
        with pytest.raises(ParameterError, match=r"controllers\['order1'\] is designed for order 1 but the plant"):
            sc.controllers["order1"]
        with pytest.raises(DesignError, match="the factory failed"):
            sc.controller("fails")
    with pytest.raises(ParameterError, match="callable factory"):
        Deferred(3)


def test_a_deferred_iafc_widens_the_assumption1_region_when_it_is_read():
    # g = 1 - x1 / 5 > 0 on x0 and on the eager IAFC's span [-1, 1], < 0 for x1 > 5 (the deferred one's span)
    plant = _plant(lambda x, t: 1.0 - x[0] / 5.0)
    narrow = _iafc(plant, (-1.0, 0.0, 1.0))
    wide = _iafc(plant, (-10.0, 0.0, 10.0))
    with pytest.raises(ParameterError, match="changes sign on the region of interest"):
        _scenario(plant, {"iafc": narrow, "wide": wide})  # eager: refused when built
    sc = _scenario(plant, {"iafc": narrow, "wide": Deferred(lambda: wide)})
    sc.controller("iafc")
    for _ in range(2):  # deferred: refused when read, every time
        with pytest.raises(ParameterError, match="changes sign on the region of interest"):
            sc.controller("wide")
    with pytest.raises(ParameterError, match="changes sign"):
        assert sc.key  # the value key reads it too
    off = _scenario(plant, {"iafc": narrow, "wide": Deferred(lambda: wide)}, check_gain_sign=False)
    assert off.controller("wide") is wide  # studied on purpose


# ------------------------------------------------------------------------------ the kept Assumption 1 check
@pytest.fixture
def count_grid(monkeypatch):
    calls = []
    real = scenario._assumption1_grid

    def counted(*a, **k):
        calls.append(a)
        return real(*a, **k)

    monkeypatch.setattr(scenario, "_assumption1_grid", counted)
    monkeypatch.setattr(scenario, "_ASSUMPTION1_CACHE", BoundedCache(256))  # what other tests kept does not count
    return calls


def test_an_equal_check_is_kept_and_any_change_of_what_it_depends_on_checks_again(count_grid):
    g = lambda x, t: 3.0 + ca.sin(x[0] * x[1]) + 0.01 * x[0]  # noqa: E731 - a g of this test only
    plant = _plant(g)
    sc = _scenario(plant, {"iafc": _iafc(plant)})
    n0 = len(count_grid)
    assert n0 == 1
    _scenario(_plant(g), {"iafc": _iafc(plant)})  # another plant object, the same g: kept
    sc.replace(u0=0.0)
    assert len(count_grid) == n0
    sc.replace(x0=[0.2, 0.0])  # x0 is on the grid
    sc.replace(T=7.0)  # T is in the message
    _scenario(plant, {"iafc": _iafc(plant, (-9.0, 0.0, 9.0))})  # the bases' span
    sc.replace(plant=_plant(lambda x, t: 3.0 + ca.sin(x[0] * x[1]) + 0.02 * x[0]))  # g
    sc.replace(plant=_plant(g).replace(name="other"))  # the name is in the message
    sc.replace(plant=_plant(lambda x, t: 3.0 + ca.sin(x[0] * x[1]) + (0.01 + 1e-15) * x[0]))  # one bit of g
    assert len(count_grid) == n0 + 6


def test_a_replaced_plant_gets_a_fresh_check_and_a_failed_check_fails_again(count_grid):
    good = _plant(lambda x, t: 2.0 + 0 * x[0])
    sc = _scenario(good, {"iafc": _iafc(good)})
    bad = _plant(lambda x, t: 1.0 - x[0] / 5.0)  # same name, order and grid; g differs
    msgs = []
    for _ in range(2):
        with pytest.raises(ParameterError, match="changes sign on the region of interest") as info:
            sc.replace(plant=bad)
        msgs.append(str(info.value))
    assert msgs[0] == msgs[1]
    assert sum(1 for a in count_grid if a[0] is bad) == 1  # computed once, refused twice
    sc.replace(plant=good)  # and the good one is still accepted
    assert list(scenario._ASSUMPTION1_CACHE.values()).count(None) >= 1


def test_the_check_cache_stays_bounded(monkeypatch, count_grid):
    monkeypatch.setattr(scenario, "_ASSUMPTION1_CACHE", BoundedCache(3))
    for i in range(6):
        p = _plant(lambda x, t, i=i: 2.0 + i + 0 * x[0])
        _scenario(p, {})
    assert len(scenario._ASSUMPTION1_CACHE) <= 3


# ------------------------------------------------------------------------------- the kept design checks
def test_kept_poles_are_copies_and_equal_a_fresh_computation():
    k = np.array([10.0, 1.0])
    p1 = poles.error_poles(k)
    p1[0] = 99.0  # the caller's copy
    p2 = poles.error_poles([10, 1])
    np.testing.assert_array_equal(p2, poles._error_poles(k))
    np.testing.assert_allclose(np.sort(p2.real), np.sort(np.roots([1.0, 10.0, 1.0]).real), rtol=1e-14)
    np.testing.assert_array_equal(poles.error_poles([3.0, 2.0]), [-2.0, -1.0])  # another k: another entry


def test_a_k_that_fails_fails_again():
    for _ in range(2):
        with pytest.raises(DesignError, match="is not Hurwitz"):
            poles.check_hurwitz([-1.0, 1.0])
    for _ in range(2):
        with pytest.raises(DesignError, match="cannot be computed accurately"):
            poles.error_poles([1e200, 1e-200])


def test_kept_lyapunov_checks_cannot_return_a_stale_p():
    k, P, Q = np.array([10.0, 1.0]), np.array([[255.0, 25.0], [25.0, 5.0]]), 50.0
    a = lyapunov.check_lyapunov(k, P, Q)
    a[0, 0] = -1.0  # the caller's copy
    np.testing.assert_array_equal(lyapunov.check_lyapunov(k, P, Q), P)
    for _ in range(2):  # the same P for other gains or another Q: refused, each time
        with pytest.raises(DesignError, match="does not solve"):
            lyapunov.check_lyapunov([5.0, 1.0], P, Q)
        with pytest.raises(DesignError, match="does not solve"):
            lyapunov.check_lyapunov(k, P, 20.0)
        with pytest.raises(DesignError, match="does not solve"):
            lyapunov.check_lyapunov(k, P + np.array([[1.0, 0.0], [0.0, 0.0]]), Q)
    np.testing.assert_array_equal(lyapunov.check_lyapunov(k, P, Q), P)
    np.testing.assert_array_equal(lyapunov.check_lyapunov(k, P), P)  # without Q: the other condition, its own entry


def test_the_reference_order_kept_is_per_order():
    ref = h.Reference(derivatives=[lambda t: ca.sin(t), lambda t: ca.cos(t)])  # y_m and y_m' only
    p1, p2 = _plant(lambda x, t: 2.0 + 0 * x[0], n=1), _plant(lambda x, t: 2.0 + 0 * x[0])
    Scenario(name="t", plant=p1, reference=ref, x0=[0.0])  # order 1 needs y_m': given
    for _ in range(2):  # order 2 needs y_m'': refused, also after order 1 was kept
        with pytest.raises(ParameterError, match="gives 1 derivatives but 2 are needed"):
            Scenario(name="t", plant=p2, reference=ref, x0=[0.0, 0.0])
    Scenario(name="t", plant=p1, reference=ref, x0=[0.0])


# ------------------------------------------------------------------ the scalar loop, a chunk at a time
def test_a_chunk_through_the_scalar_loop_gives_the_per_run_rows(monkeypatch):
    from hysfuzz.simulation.batched import use_batched_loop
    from hysfuzz.sweeps import runner, sweep

    plan = [{"plant.a": a, "x0[0]": x} for a, x in ((0.6, 0.3), (1.4, 60.0), (1.0, 0.2), (0.9, 0.3), (1.2, 0.1))]
    kw = dict(progress=False, T=1.0, processes=False, workers=1, state_bound=50.0)  # run 1 starts above the bound
    with use_batched_loop(False):
        one = sweep("example1", plan, chunk_size=1, **kw).table  # run_one, run by run
        seen = []
        real = runner._scalar_rows
        monkeypatch.setattr(runner, "_scalar_rows", lambda spec, chunk: seen.append(len(chunk)) or real(spec, chunk))
        chunked = sweep("example1", plan, chunk_size=5, **kw).table
    assert seen == [5]
    assert list(one.status) == list(chunked.status) == ["ok", "failed", "ok", "ok", "ok"]
    assert one.error[1] == chunked.error[1]
    assert one.error[1].startswith("SimulationError: sampled simulation of example1") and "state_bound" in one.error[1]
    for col in ("mse", "mse_after", "max_abs_e", "max_abs_u", "resolved"):
        assert list(one[col].iloc[[0, 2, 3, 4]]) == list(chunked[col].iloc[[0, 2, 3, 4]]), col


def test_the_controllers_mapping_hashes_and_compares_by_value():
    a, b = examples.example1(), examples.example1()
    assert a.controllers == b.controllers and hash(a.controllers) == hash(b.controllers)
    assert a.controllers != examples.example1(seed=1).controllers
    assert "deferred" in repr(examples.example1().controllers)


def test_bounded_cache_drops_the_least_recently_used_and_refuses_a_zero_size():
    c = BoundedCache(2)
    c.store("a", 1)
    c.store("b", 2)
    assert c.lookup("a") == (True, 1)  # a is now the most recently used
    c.store("c", 3)  # so b goes
    assert c.lookup("b") == (False, None) and c.lookup("a") == (True, 1) and len(c) == 2
    c.store("a", None)  # a kept None is a hit, not a miss (a check that passed keeps None)
    assert c.lookup("a") == (True, None)
    c.clear()
    assert len(c) == 0 and c.values() == []
    with pytest.raises(ValueError, match="maxsize must be at least 1"):
        BoundedCache(0)


# ------------------------------------------------------------------------ the fast path's templates across sweeps
def test_sweeps_of_an_example_share_its_classification_and_template(monkeypatch):
    from hysfuzz.sweeps import integers, runner, uniform

    params = {"plant.a": uniform(0.5, 1.5), "seed": integers(0, 100)}
    kw = dict(runs=3, progress=False, T=0.2)
    h.sweep("example1", params, seed=1, **kw)
    calls = []
    real = runner._classify
    monkeypatch.setattr(runner, "_classify", lambda *a: calls.append(a) or real(*a))
    second = h.sweep("example1", params, seed=2, **kw)  # other draws, another specification hash
    assert calls == [] and (second.table.status == "ok").all()
    # a builder registered under the same name is another source: classified and built again, its own numbers
    alt = lambda seed=0, *, a=1.0, u_max=examples.PAPER_U_S: examples.example1(seed, a=2 * a, u_max=u_max)  # noqa: E731
    monkeypatch.setitem(examples.EXAMPLES, "example1", alt)
    third = h.sweep("example1", params, seed=2, **kw)
    assert len(calls) == 1
    for _, row in third.table.iterrows():
        ref = h.simulate(alt(int(row["seed"]), a=float(row["plant.a"])), mode="sampled", T=0.2)
        assert row["mse"] == pytest.approx(ref.mse(), rel=1e-9)
    assert not np.allclose(third.table.mse, second.table.mse)  # the same draws, another plant
