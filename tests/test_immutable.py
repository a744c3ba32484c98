"""Immutable design objects, derived quantities derived in one place, value keys (#12 item 1)."""

from __future__ import annotations

import copy
import pickle

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from frozen_helpers import array_attributes, frozen_objects, get_path

import hysfuzz
from hysfuzz import examples
from hysfuzz._frozen import ImmutableError
from hysfuzz.controllers.iafc import IAFC, Projection
from hysfuzz.design import companion
from hysfuzz.errors import DesignError, ParameterError
from hysfuzz.fuzzy import FuzzyBasis
from hysfuzz.hysteresis import BacklashLike, GeneralizedDuhem
from hysfuzz.plant import Plant
from hysfuzz.reference import Reference, sinusoid

PAPER_P = np.array([[255.0, 25.0], [25.0, 5.0]])


@pytest.fixture(scope="module")
def sc():
    return examples.example1()


def lyap(k, Q):
    """Independent solution of (28) by scipy: Lambda^T P + P Lambda = -Q."""
    L = companion(k)
    return scipy.linalg.solve_continuous_lyapunov(L.T, -np.asarray(Q, dtype=float))


# ----------------------------------------------------------------------------------------- mutation raises
def test_attribute_assignment_raises(sc):
    iafc, abc = sc.controller("iafc"), sc.controller("abc")
    for obj, name, value in [
        (iafc, "k", np.array([1.0, 10.0])), (iafc, "P", np.eye(2)), (iafc, "gamma1", 5.0), (iafc, "_Pb", None),
        (abc, "c", 5.0), (abc, "gamma", 1.0), (sc, "T", 5.0), (sc, "x0", [0, 0]), (sc.plant, "hysteresis", None),
        (sc.plant, "name", "x"), (sc.reference, "name", "x"), (sc.plant.hysteresis, "alpha", 2.0),
        (iafc.basis_f, "_widths", 2.0),
    ]:
        with pytest.raises(ImmutableError, match="immutable"):
            setattr(obj, name, value)
    with pytest.raises(ImmutableError):
        del iafc.k
    # ImmutableError is both a ParameterError and the AttributeError a frozen object conventionally raises
    assert issubclass(ImmutableError, ParameterError) and issubclass(ImmutableError, AttributeError)


def test_held_arrays_are_read_only(sc):
    iafc, abc = sc.controller("iafc"), sc.controller("abc")
    for a in (iafc.k, iafc.P, iafc.Q, iafc.theta_f0, iafc.theta_g0, iafc._Pb, iafc._Kfb, abc.c, abc.Gamma,
              abc.theta_hat0, sc.x0, iafc.basis_f.centres[0], iafc.basis_f.widths):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 5.0


def test_controllers_mapping_is_frozen(sc):
    with pytest.raises(ImmutableError):
        sc.controllers["iafc"] = sc.controller("abc")
    with pytest.raises(ImmutableError):
        sc.controllers.pop("iafc")
    with pytest.raises(ImmutableError):
        sc.paper["mse"]["iafc"] = 1.0
    sc2 = sc.replace(controllers={**sc.controllers, "iafc2": sc.controller("iafc").replace(gamma1=5.0)})
    assert set(sc2.controllers) == {"iafc", "abc", "iafc2"} and set(sc.controllers) == {"iafc", "abc"}


def test_user_arrays_are_not_frozen_behind_their_back():
    k = np.array([10.0, 1.0])
    sc = examples.example1()
    ctrl = sc.controller("iafc").replace(k=k)
    k[0] = 3.0  # the caller's array stays writeable and the controller keeps its own value
    assert ctrl.k.tolist() == [10.0, 1.0]


def test_pickle_round_trip_stays_frozen(sc):
    b = sc.controller("iafc").basis_g
    b2 = pickle.loads(pickle.dumps(b))
    assert b2 == b and b2.key == b.key
    with pytest.raises(ValueError, match="read-only"):
        b2.widths[0] = 3.0
    with pytest.raises(ImmutableError):
        b2._name = "x"
    d = copy.deepcopy(sc.plant.hysteresis)
    assert d == sc.plant.hysteresis
    with pytest.raises(ImmutableError):
        d.c = 1.0


# ----------------------------------------------------------------------------------------- P derived once
def test_paper_P_is_kept_while_it_solves_28(sc):
    ctrl = sc.controller("iafc")
    np.testing.assert_array_equal(ctrl.P, PAPER_P)
    np.testing.assert_allclose(ctrl.P, lyap([10, 1], 50 * np.eye(2)), rtol=1e-12)


@pytest.mark.parametrize("k", [[1, 10], [4, 4], [20, 3]])
def test_replace_k_rederives_P(sc, k):
    ctrl = sc.controller("iafc").replace(k=k)
    np.testing.assert_allclose(ctrl.P, lyap(k, 50 * np.eye(2)), rtol=1e-10)
    np.testing.assert_allclose(ctrl._Pb, ctrl.P[:, -1], rtol=0)
    np.testing.assert_array_equal(ctrl._Kfb, np.asarray(k, dtype=float)[::-1])
    # the stale paper P would fail (28): L^T P + P L has the eigenvalue +94.5 for k = [1, 10]
    if k == [1, 10]:
        L = companion(k)
        assert np.max(np.linalg.eigvalsh(L.T @ PAPER_P + PAPER_P @ L)) == pytest.approx(94.5, abs=0.05)


@pytest.mark.parametrize("Q", [10.0, [[30.0, 5.0], [5.0, 20.0]]])
def test_replace_Q_rederives_P(sc, Q):
    ctrl = sc.controller("iafc").replace(Q=Q)
    Qm = Q * np.eye(2) if np.ndim(Q) == 0 else np.asarray(Q)
    np.testing.assert_allclose(ctrl.P, lyap([10, 1], Qm), rtol=1e-10)
    np.testing.assert_allclose(ctrl.Q, Qm)


def test_replace_with_the_same_k_and_Q_keeps_the_paper_P(sc):
    ctrl = sc.controller("iafc")
    same = ctrl.replace(k=np.array([10.0, 1.0]), Q=50 * np.eye(2))
    np.testing.assert_array_equal(same.P, PAPER_P)
    assert same == ctrl and same.key == ctrl.key


def test_replace_other_parameter_keeps_valid_P(sc):
    ctrl = sc.controller("iafc").replace(gamma1=5.0)
    np.testing.assert_array_equal(ctrl.P, PAPER_P)
    assert ctrl.gamma1 == 5.0


def test_inconsistent_explicit_P_is_refused(sc):
    base = sc.controller("iafc")
    with pytest.raises(DesignError, match="relative residual"):
        base.replace(k=[1, 10], P=PAPER_P)  # P and Q = 50 given, P solves (28) for k = [10, 1] only
    with pytest.raises(DesignError, match="relative residual"):
        base.replace(P=PAPER_P * 1.01)  # 1 % off: residual 0.01 > 1e-6
    with pytest.raises(DesignError, match=r"negative definite but has the eigenvalue \+94\.5"):
        base.replace(k=[1, 10], P=PAPER_P, Q=None)
    with pytest.raises(DesignError, match="positive definite"):
        base.replace(P=[[1.0, 2.0], [2.0, 1.0]], Q=None)


def test_P_without_Q_is_checked_and_replace_k_refused(sc):
    ctrl = sc.controller("iafc").replace(Q=None)  # the paper's P alone: negative definite L^T P + P L
    assert ctrl.Q is None
    np.testing.assert_array_equal(ctrl.P, PAPER_P)
    with pytest.raises(ParameterError, match="explicit P and no Q"):
        ctrl.replace(k=[4, 4])
    np.testing.assert_allclose(ctrl.replace(k=[4, 4], Q=50.0).P, lyap([4, 4], 50 * np.eye(2)), rtol=1e-10)


def test_P_and_Q_together_are_allowed_and_checked():
    sc = examples.example1()
    c = sc.controller("iafc")
    ctrl = IAFC(c.basis_f, c.basis_g, [10, 1], c=3.1635, d=2.8, gamma1=1, gamma2=1, theta_f0=np.zeros(25),
                theta_g0=np.ones(9), Q=50.0, P=lyap([10, 1], 50 * np.eye(2)))
    np.testing.assert_allclose(ctrl.P, PAPER_P, rtol=1e-12)


# ----------------------------------------------------------------------------------------- value keys
def test_equal_values_built_separately_have_equal_keys():
    a, b = examples.example1(), examples.example1()
    # example 1 builds its reference and bases once (frozen values, shared by every build): compare a fresh one
    for x, y in [(a, b), (a.plant, b.plant), (a.reference, sinusoid(0.5, 2.3)),
                 (a.controller("iafc"), b.controller("iafc")),
                 (a.controller("abc"), b.controller("abc")), (a.plant.hysteresis, b.plant.hysteresis)]:
        assert x is not y
        assert x.key == y.key and x == y and hash(x) == hash(y)
    # normalised arguments: a list, a tuple and an array of the same numbers are one value
    c = a.controller("iafc")
    assert c.replace(k=(10, 1)).key == c.replace(k=np.array([10.0, 1.0])).key
    assert BacklashLike(1, 0.345, 3.1635).key == BacklashLike(1.0, 0.345, 3.1635).key
    # callables keyed by their expression, not identity: two lambdas building one expression
    r1 = Reference(lambda t: 0.5 * ca.sin(2.3 * t))
    r2 = Reference(lambda t: 0.5 * ca.sin(2.3 * t))
    assert r1.key == r2.key == Reference(lambda t: 0.5 * ca.sin(2.3 * t), name="y_m").key
    assert sinusoid(0.5, 2.3).key == sinusoid(0.5, 2.3).key


def test_every_parameter_change_changes_the_key():
    sc = examples.example1()
    iafc, abc = sc.controller("iafc"), sc.controller("abc")
    keys = {iafc.key}
    for ch in [dict(k=[10, 2]), dict(gamma1=35.000001), dict(gamma2=2.0), dict(c=3.0), dict(d=2.0), dict(beta=0.5),
               dict(Q=49.0), dict(direction_band=0.2), dict(theta_f0=np.zeros(25)), dict(projection=Projection(0.01)),
               dict(basis_g=FuzzyBasis([[1.0, 1.5, 3.1], [1.0, 1.5, 3.0]], name="eta"))]:
        k = iafc.replace(**ch).key
        assert k not in keys, ch
        keys.add(k)
    assert len({abc.key, abc.replace(c=15.000001).key, abc.replace(gamma=0.6).key, abc.replace(eta=0.6).key,
                abc.replace(robust="sign").key}) == 5
    # plant parameters inside a user callable change the expression, so the key (1e-13 relative is enough)
    assert examples.example1(a=1.0).plant.key != examples.example1(a=1.0 + 1e-13).plant.key
    assert examples.example1(seed=1).key != sc.key
    assert sc.replace(T=5.0).key != sc.key and sc.replace(x0=[0.3, 1e-9]).key != sc.key
    assert sc.plant.with_hysteresis(BacklashLike(1.0, 0.345, 3.2)).key != sc.plant.key
    assert sinusoid(0.5, 2.3).key != sinusoid(0.5, 2.3000001).key
    d1 = GeneralizedDuhem.backlash_like(1.0, 0.345, 3.1635)
    assert d1.key == GeneralizedDuhem.backlash_like(1.0, 0.345, 3.1635).key
    assert d1.key != GeneralizedDuhem.backlash_like(1.0, 0.345, 3.1635, alpha_down=2.0).key


def test_keys_are_stable_strings():
    k = BacklashLike(1.0, 0.345, 3.1635).key
    assert isinstance(k, str) and len(k) == 64 and int(k, 16) >= 0


# ----------------------------------------------------------------------------------------- non-mutating APIs
def test_with_symbols_leaves_the_original_alone(sc):
    ctrl = sc.controller("iafc")
    g = ca.SX.sym("g")
    sym = ctrl.with_symbols(gamma1=g)
    assert ctrl.gamma1 == 35.0 and sym.gamma1 is g
    rate = sym.rate(ca.SX.sym("x", 2), ca.SX.sym("z", 34), ca.SX.sym("r", 3), ca.SX(1.0))
    assert any(str(v) == "g" for v in ca.symvar(rate))  # the symbol reached the law
    with pytest.raises(ImmutableError):
        sym.gamma1 = 1.0
    with pytest.raises(ImmutableError, match="no value key"):
        _ = sym.key
    # the ABC's gains shape its recursion in the constructor: a symbol could not reach it, so it is refused
    with pytest.raises(ParameterError, match=r"cannot take \['c'\] as CasADi symbols"):
        sc.controller("abc").with_symbols(c=ca.SX.sym("c"))
    with pytest.raises(ParameterError, match="cannot take"):
        ctrl.with_symbols(k=ca.SX.sym("k"))  # P depends on k


def test_plant_with_free_symbols_is_detected():
    a = ca.SX.sym("a")
    pl = Plant(1, F=lambda x, t: a * x[0], g=lambda x, t: 1.0, hysteresis=BacklashLike(1, 0.3, 3))
    assert pl.has_free_symbols
    assert pl.rhs_function.has_free()
    assert not examples.example1().plant.has_free_symbols
    assert pl.allow_free_symbols() is None  # kept, a no-op


def test_scenario_validate_does_not_mutate(sc):
    before = sc.key
    sc.validate()
    assert sc.key == before


def test_package_exports_still_work():
    assert hysfuzz.Scenario is not None


@pytest.mark.parametrize("build, change", [
    (lambda: hysfuzz.BoucWen(k=1.0, a=0.5), dict(a=0.6)),
    (lambda: hysfuzz.DeadZone(m_r=1.0, b_r=0.2), dict(b_r=0.3)),
    (lambda: hysfuzz.Backlash(r=0.2), dict(m=2.0)),
    (lambda: hysfuzz.PrandtlIshlinskii([0.0, 0.1, 0.2], [1.0, 0.5, 0.25]), dict(p=[1.0, 0.5, 0.26])),
    (lambda: hysfuzz.GeneralizedDuhem(lambda w, u: 1.0 + 0 * w, lambda w, u: 2.0 + 0 * u), dict(substeps=8)),
])
def test_every_hysteresis_model_is_a_frozen_value(build, change):
    m1, m2 = build(), build()
    assert m1 is not m2 and m1.key == m2.key and m1 == m2
    m3 = m1.replace(**change)
    assert m3.key != m1.key and m3 != m1
    name = next(iter(change))
    with pytest.raises(ImmutableError):
        setattr(m1, name, change[name])
    for v in vars(m1).values():
        if isinstance(v, np.ndarray):
            assert not v.flags.writeable


def test_feedforward_and_duhem_keys_follow_the_expressions():
    f1 = hysfuzz.GeneralizedDuhem(lambda w, u: 1.0 + 0 * w, lambda w, u: 2.0 + 0 * u)
    f2 = hysfuzz.GeneralizedDuhem(lambda w, u: 1.0 + 0 * w, lambda w, u: 2.0 + 1e-12 + 0 * u)
    assert f1.key != f2.key
    sc = examples.example1()
    inner = sc.controller("iafc").replace(c=1.0, d=0.0)
    pi = hysfuzz.PrandtlIshlinskii.uniform(3.1635, 2.8)
    a = hysfuzz.FeedForwardCompensated(inner, pi.inverse())
    b = hysfuzz.FeedForwardCompensated(inner.replace(gamma1=35.0), hysfuzz.PrandtlIshlinskii.uniform(3.1635, 2.8)
                                       .inverse())
    assert a.key == b.key and a.replace(tau=2e-3).key != a.key
    with pytest.raises(ImmutableError):
        a.tau = 1.0


def test_the_fast_argument_record_equals_inspects_binding():
    """FrozenMeta records a constructor's arguments without inspect.bind where the signature allows; it must give
    what bind + apply_defaults gives (names, values, order) for every frozen object the examples build."""
    import inspect

    from hysfuzz._frozen import Frozen, _fast_arguments, _signature

    seen: dict[type, object] = {}
    for o in frozen_objects()[1]:
        if isinstance(o, Frozen):
            seen.setdefault(type(o), o)
    assert len(seen) >= 6
    for cls, obj in seen.items():
        kw = dict(obj._init_args)
        fast = _fast_arguments(cls, (), kw)
        if fast is None:
            continue
        bound = _signature(cls).bind(object(), **kw)
        bound.apply_defaults()
        ref = dict(bound.arguments)
        ref.pop(next(iter(ref)))
        assert list(fast) == list(ref) and all(fast[k] is ref[k] for k in ref), cls.__name__
        # an unknown name, or one given twice, takes the plain rule (and the constructor's own error)
        assert _fast_arguments(cls, (), {**kw, "no_such_argument": 1}) is None
    iafc = hysfuzz.examples.example1().controller("iafc")
    kw = {k: v for k, v in iafc._init_args.items() if k not in ("basis_f", "basis_g", "k")}
    ia = iafc._init_args
    pos = _fast_arguments(type(iafc), (ia["basis_f"], ia["basis_g"], ia["k"]), kw)
    assert list(pos) == list(iafc._init_args) and all(pos[k] is v for k, v in iafc._init_args.items())
    assert _fast_arguments(type(iafc), (iafc.basis_f,), {"basis_f": iafc.basis_f}) is None  # given twice
    assert inspect.signature(type(iafc).__init__).parameters["direction_width"].default is None


# ----------------------------------------------------------------------------------------- numpy re-flagging (#23)
def test_no_array_a_frozen_object_hands_out_can_be_made_writeable():
    """An adversary: every array attribute of every frozen object, setflags(write=True) then a write. Either
    numpy refuses the flag, or the write does not reach the object; the keys and a run stay as they were."""
    scenarios, objs = frozen_objects()
    names = {type(o).__name__ for o in objs}
    assert {"Scenario", "Plant", "BacklashLike", "FuzzyBasis", "IAFC", "AdaptiveBackstepping", "Reference",
            "Design"} <= names, names
    keys0 = [o.key for o in objs if isinstance(o, hysfuzz._frozen.Frozen)]
    sc1 = scenarios[0]
    run0 = hysfuzz.simulate(sc1, "iafc", mode="sampled", T=0.05, dt=1e-3)
    # what the constructor builds again from the recorded arguments (replace) must not move either
    rebuilt0 = [o.replace().key for o in objs if isinstance(o, hysfuzz._frozen.Frozen)]
    checked = refused = 0
    for o in objs:
        for path, a in list(array_attributes(o)):
            checked += 1
            before = np.array(a, copy=True)
            try:
                a.setflags(write=True)
            except ValueError:
                refused += 1
                continue
            # only a property computing a fresh array may hand out a writeable one (Design.b, .feedback_gains)
            assert path.split("[")[0] not in vars(o), f"{type(o).__name__}.{path} held and re-flaggable"
            if a.size and a.dtype.kind in "fc":
                a[...] = a + 1.0
            elif a.size and a.dtype.kind == "b":
                a[...] = ~a
            np.testing.assert_array_equal(get_path(o, path), before, err_msg=f"{type(o).__name__}.{path}")
    assert checked >= 100 and refused >= 100, (checked, refused)
    assert [o.key for o in objs if isinstance(o, hysfuzz._frozen.Frozen)] == keys0
    assert [o.replace().key for o in objs if isinstance(o, hysfuzz._frozen.Frozen)] == rebuilt0 == keys0
    run1 = hysfuzz.simulate(sc1, "iafc", mode="sampled", T=0.05, dt=1e-3)
    np.testing.assert_array_equal(run1.x, run0.x)
    np.testing.assert_array_equal(run1.z, run0.z)


def test_the_issue_23_recipe_is_refused():
    sc = examples.example1()
    P = sc.controller("iafc").P
    for a in (P, P.base, sc.x0, sc.x0.base, sc.controller("abc").c):
        if a is not None:
            with pytest.raises(ValueError, match="WRITEABLE"):
                a.setflags(write=True)
    np.testing.assert_array_equal(sc.controller("iafc").P, PAPER_P)
    # a pickled or deep-copied object comes back with writeable arrays, which it locks again
    b = sc.controller("iafc").basis_g
    for again in (pickle.loads(pickle.dumps(b)), copy.deepcopy(b)):
        for a in (again.widths, again.centres[0], again.at_origin):
            with pytest.raises(ValueError, match="WRITEABLE"):
                a.setflags(write=True)


def test_constructor_arguments_are_recorded_as_copies():
    """The caller's list or array, changed after the constructor returned, changes neither the key nor what
    replace builds (the recorded arguments were the caller's own objects before #23)."""
    iafc = examples.example1().controller("iafc")
    for k in (np.array([10.0, 1.0]), [10.0, 1.0]):
        ctrl = iafc.replace(k=k)
        k[0] = 3.0
        assert ctrl.key == iafc.key
        np.testing.assert_array_equal(ctrl.replace(gamma1=35.0).k, [10.0, 1.0])
    centres = [[-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]]
    b = FuzzyBasis(centres)
    key = b.key
    centres[0][0] = -5.0
    assert b.key == key and b.replace().key == key
