"""Bad input at every entry (#8): one typed exception whose message names the parameter, the value and the rule.

Each case is built from example 1 (``hysfuzz.examples.example1``) with one thing broken; the expected message
fragments are the parameter's name, the offending value and the rule it breaks.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from cli_helpers import assert_cli_error

import hysfuzz as h
from hysfuzz.errors import DesignError, HysfuzzError, OutputExistsError, ParameterError, SimulationError
from hysfuzz.simulation import check_grid

SC = h.examples.example1()
CTRL = SC.controller("iafc")
PLANT = SC.plant


def _sim(**kw):
    return lambda: h.simulate(SC, **kw)


CASES = {
    # hysteresis (2): c > B > 0, alpha != 0, finite
    "c<B": (lambda: h.BacklashLike(1.0, 0.345, 0.3), ParameterError, ["c must exceed B", "c=0.3", "B=0.345"]),
    "c=B": (lambda: h.BacklashLike(1.0, 0.345, 0.345), ParameterError, ["c must exceed B", "c=0.345"]),
    "alpha=0": (lambda: h.BacklashLike(0.0, 0.345, 3.1635), ParameterError, ["alpha must be non-zero", "alpha=0"]),
    "alpha=nan": (lambda: h.BacklashLike(np.nan, 0.345, 3.1635), ParameterError, ["alpha must be finite", "nan"]),
    "B=inf": (lambda: h.BacklashLike(1.0, np.inf, 3.1635), ParameterError, ["B must be finite", "inf"]),
    "B=0": (lambda: h.BacklashLike(1.0, 0.0, 3.1635), ParameterError, ["B must be positive", "B=0"]),
    "c=str": (lambda: h.BacklashLike(1.0, 0.3, "x"), ParameterError, ["c must be a real number", "'x'"]),
    # gains: k Hurwitz (15), gamma > 0, Q and P symmetric positive definite (28)
    "k not Hurwitz": (lambda: CTRL.replace(k=[-1.0, 1.0]), DesignError, ["k = [-1, 1] is not Hurwitz", "s^2 - s + 1"]),
    "k marginal": (lambda: CTRL.replace(k=[10.0, 0.0]), DesignError, ["k = [10, 0] is not Hurwitz", "[0]"]),
    "k wrong order": (lambda: CTRL.replace(k=[6.0, 11.0, 6.0]), ParameterError, ["basis_f must have 3 inputs"]),
    "gamma1=0": (lambda: CTRL.replace(gamma1=0.0), ParameterError, ["gamma1 must be positive", "gamma1=0"]),
    "gamma2<0": (lambda: CTRL.replace(gamma2=-1.0), ParameterError, ["gamma2 must be positive", "gamma2=-1"]),
    "gamma2=nan": (lambda: CTRL.replace(gamma2=np.nan), ParameterError, ["gamma2 must be finite", "nan"]),
    "Q asymmetric": (
        lambda: CTRL.replace(P=None, Q=[[50, 1], [0, 50]]),
        DesignError, ["Q must be symmetric", "[0.0, 50.0]"],
    ),
    "Q indefinite": (
        lambda: CTRL.replace(P=None, Q=[[1, 2], [2, 1]]),
        DesignError, ["Q must be positive definite", "[-1, 3]"],
    ),
    "Q scalar<0": (lambda: CTRL.replace(P=None, Q=-5.0), DesignError, ["Q must be positive definite", "Q=-5"]),
    "Q shape": (lambda: CTRL.replace(P=None, Q=np.eye(3)), DesignError, ["Q must have shape (2, 2)", "(3, 3)"]),
    "P indefinite": (lambda: CTRL.replace(P=[[1, 2], [2, 1]]), DesignError, ["P must be positive definite", "[-1, 3]"]),
    "P off (28)": (lambda: CTRL.replace(Q=40.0, P=[[255.0, 25.0], [25.0, 5.0]]), DesignError,
                   ["P does not solve (28)", "relative residual"]),
    "projection eps": (lambda: h.Projection(eps=0.0), ParameterError, ["projection eps must be positive", "eps=0"]),
    "projection M_g": (lambda: h.Projection(M_g=-1.0), ParameterError, ["projection M_g must be positive", "M_g=-1"]),
    "sigma<0": (lambda: h.Modification(sigma=-1.0), ParameterError, ["sigma must be non-negative", "sigma=-1"]),
    "dead_zone nan": (lambda: h.Modification(dead_zone=np.nan), ParameterError, ["dead_zone must be finite"]),
    "toward": (lambda: h.Modification(sigma=0.1, toward="prior"), ParameterError, ["toward must be", "prior"]),
    # fuzzy bases (17): non-empty, strictly increasing centres, widths > 0
    "no inputs": (lambda: h.FuzzyBasis([]), ParameterError, ["centres must list the centres", "[]"]),
    "empty centres": (lambda: h.FuzzyBasis([[0.0, 1.0], []]), ParameterError, ["centres[1] must be non-empty"]),
    "decreasing": (lambda: h.FuzzyBasis([[0.0, 2.0, 1.0]]), ParameterError, ["strictly increasing", "[0.0, 2.0, 1.0]"]),
    "repeated": (lambda: h.FuzzyBasis([[0.0, 1.0, 1.0]]), ParameterError, ["strictly increasing", "[0.0, 1.0, 1.0]"]),
    "width=0": (
        lambda: h.FuzzyBasis([[0.0, 1.0]], widths=0.0),
        ParameterError, ["widths must be finite and > 0", "[0.0]"],
    ),
    "width<0": (lambda: h.FuzzyBasis([[0.0, 1.0]], widths=[-1.0]), ParameterError, ["widths", "[-1.0]"]),
    "centre inf": (lambda: h.FuzzyBasis([[0.0, np.inf]]), ParameterError, ["centres[0] must be finite", "inf"]),
    # shapes
    "theta_f0 length": (
        lambda: CTRL.replace(theta_f0=np.zeros(24)),
        ParameterError, ["theta_f0 must have length 25", "24"],
    ),
    "theta_g0 length": (
        lambda: CTRL.replace(theta_g0=np.ones(25)),
        ParameterError, ["theta_g0 must have length 9", "25"],
    ),
    "theta_g0 nan": (lambda: CTRL.replace(theta_g0=np.full(9, np.nan)), ParameterError, ["theta_g0 must be finite"]),
    "g-hat(0) <= 0": (lambda: CTRL.replace(theta_g0=np.zeros(9)), ParameterError, ["g-hat <= 0", "projection"]),
    "x0 order (scenario)": (lambda: SC.replace(x0=[0.3]), ParameterError, ["x0 must have length 2", "length 1"]),
    "x0 order (simulate)": (_sim(x0=[0.3, 0.0, 0.0]), ParameterError, ["x0 must have length 2", "length 3"]),
    "x0 nan": (_sim(x0=[np.nan, 0.0]), ParameterError, ["x0 must be finite", "nan"]),
    "z0 length": (_sim(z0=np.zeros(3)), ParameterError, ["z0 must have length 34", "length 3"]),
    # times
    "T=0": (_sim(T=0.0), ParameterError, ["T must be positive", "T=0"]),
    "T<0 (scenario)": (lambda: SC.replace(T=-1.0), ParameterError, ["T must be positive", "T=-1"]),
    "T=inf": (_sim(T=np.inf), ParameterError, ["T must be finite", "inf"]),
    "dt=0": (_sim(dt=0.0), ParameterError, ["dt must be positive", "dt=0"]),
    "Ts<0": (_sim(dt=-1e-3, mode="sampled"), ParameterError, ["dt must be positive", "dt=-0.001"]),
    "Ts>T": (_sim(T=1.0, dt=2.0, mode="sampled"), ParameterError, ["dt must not exceed T", "dt=2", "T=1"]),
    "T not k dt": (_sim(T=1.0, dt=0.3), ParameterError, ["whole number of dt steps", "dt=0.3"]),
    "grid repeats": (
        lambda: check_grid("t_eval", [0.0, 1.0, 1.0]),
        ParameterError, ["t_eval must be strictly increasing", "t_eval[2]=1"],
    ),
    "grid decreases": (
        lambda: check_grid("t_eval", [0.0, 2.0, 1.0]),
        ParameterError, ["strictly increasing", "t_eval[2]=1"],
    ),
    "grid one point": (lambda: check_grid("t_eval", [0.0]), ParameterError, ["at least two points"]),
    "mse window": (lambda: h.simulate(SC, T=0.01, mode="sampled").mse(after=5.0), ParameterError, ["no samples", "5"]),
    # the other simulate options
    "mode": (_sim(mode="euler"), ParameterError, ["mode must be one of", "'euler'"]),
    "controller": (_sim(controller="nope"), ParameterError, ["controller must be one of", "'nope'"]),
    "tau=0": (_sim(tau=0.0), ParameterError, ["tau must be positive", "tau=0"]),
    # the width of the sign is the controller's (IAFC(direction_width=)) now: the old keyword is refused, not ignored
    "sign_eps removed": (_sim(sign_eps=0.03), ParameterError, ["sign_eps was removed", "direction_width"]),
    "direction_width<0": (lambda: SC.controller("iafc").replace(direction_width=-1.0), ParameterError,
                          ["direction_width must be non-negative", "direction_width=-1"]),
    "max_num_steps": (_sim(max_num_steps=0), ParameterError, ["max_num_steps must be a positive integer", "0"]),
    "substeps": (_sim(mode="sampled", substeps=0), ParameterError, ["substeps must be a positive integer", "0"]),
    "state_bound": (_sim(state_bound=-1.0), ParameterError, ["state_bound must be positive", "-1"]),
    # references: an order-2 plant needs y_m, y_m', y_m''
    "too few derivatives": (
        lambda: SC.replace(reference=h.Reference(derivatives=[lambda t: ca.sin(t), lambda t: ca.cos(t)])),
        ParameterError, ["gives 1 derivatives but 2 are needed"],
    ),
    "reference not scalar": (
        lambda: h.Reference(lambda t: ca.vertcat(t, t)),
        ParameterError, ["must be scalar", "(2, 1)"],
    ),
    "reference raises": (lambda: h.Reference(lambda t: t + "x"), ParameterError, ["must build a CasADi expression"]),
    "reference both": (
        lambda: h.Reference(lambda t: t, derivatives=[lambda t: t]),
        ParameterError, ["exactly one of fn"],
    ),
    # plants and examples
    "plant n=0": (
        lambda: h.Plant(0, F=lambda x, t: 0, g=lambda x, t: 1, hysteresis=PLANT.hysteresis),
        ParameterError, ["n must be a positive integer", "n=0"],
    ),
    "plant F vector": (
        lambda: h.Plant(2, F=lambda x, t: x, g=lambda x, t: 1, hysteresis=PLANT.hysteresis),
        ParameterError, ["F must be scalar", "(2, 1)"],
    ),
    "example name": (lambda: h.examples.get("example9"), ParameterError, ["example must be one of", "'example9'"]),
    "seed": (lambda: h.examples.example1(seed=-1), ParameterError, ["seed must be a non-negative integer", "-1"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_raises_one_typed_error(case):
    fn, exc_type, fragments = CASES[case]
    with pytest.raises(exc_type) as info:
        fn()
    assert isinstance(info.value, HysfuzzError)
    msg = str(info.value)
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"


def test_hierarchy():
    assert issubclass(ParameterError, HysfuzzError) and issubclass(ParameterError, ValueError)
    assert issubclass(DesignError, ParameterError)
    assert issubclass(SimulationError, HysfuzzError) and issubclass(SimulationError, RuntimeError)
    assert issubclass(OutputExistsError, HysfuzzError) and issubclass(OutputExistsError, FileExistsError)


def test_validation_happens_before_any_work():
    # a bad argument late in the list is reported although the run would take long: nothing is integrated
    with pytest.raises(ParameterError, match="substeps"):
        h.simulate(SC, mode="sampled", T=1e4, substeps=-1)  # 1e7 samples: long, within the size limit


# -- CLI: one line on stderr, exit status 2 ------------------------------------------------------------------
@pytest.mark.parametrize(
    "args, fragments",
    [
        (["design", "--k", "-1", "1"], ["k = [-1, 1] is not Hurwitz"]),
        (["design", "--k", "10", "0"], ["k = [10, 0] is not Hurwitz"]),
        (["design", "--k", "10", "1", "--q", "-5"], ["Q must be positive definite", "Q=-5"]),
        (["design", "--k", "10", "1", "--q", "0"], ["Q must be positive definite", "Q=0"]),
        (["design", "--k", "10", "1", "--q", "nan"], ["Q must be finite", "nan"]),
        (["design", "--k", "10", "1", "--q", "inf"], ["Q must be finite", "inf"]),
        (["design", "--k", "nan", "1"], ["k", "nan"]),
        (["design", "--poles", "1", "-2"], ["not Hurwitz"]),
        (["design", "--poles", "-1+2j", "-3"], ["complex-conjugate pairs"]),
    ],
)
def test_cli_design_errors_are_one_line(args, fragments):
    assert_cli_error(args, *fragments)


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["run", "example9"], ["example must be one of", "example9"]),
        (["run", "example1", "--T", "-1"], ["T must be positive", "T=-1"]),
        (["run", "example1", "--controller", "pid"], ["controller must be one of", "pid"]),
        (["codegen", "example1", "--dt", "0", "--out", "unused"], ["--dt must be positive"]),
        (["sweep", "example1", "--param", "nope", "--range", "0", "1", "--runs", "3", "--out", "unused.csv"],
         ["cannot sweep 'nope'", "seed (or plant.seed)"]),
        (["study", "hysteresis", "--T", "-2"], ["--T must be positive", "T=-2"]),
        (["study", "hysteresis", "--T", "1", "--dt", "0.3"], ["--T must be a whole number of dt steps"]),
        (["reproduce", "--dt", "0"], ["--dt must be positive"]),
    ],
)
def test_cli_errors_of_the_other_verbs_are_one_line(args, fragments, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written, and if it were, not into the repository
    if args[0] == "study":
        args = [*args, "--out", str(tmp_path / "study")]
    assert_cli_error(args, *fragments)
    assert not any(tmp_path.iterdir())


# ----------------------------------------------------------------------------------------- bools and names (#23)
def _numeric_parameters():
    """``(object, parameter, bad value)`` for every numeric constructor parameter of every frozen object the
    examples build and of the other hysteresis models, compensators and option classes: a bool for a number, a
    bool in the first place of a vector or matrix."""
    import dataclasses
    import numbers

    from frozen_helpers import frozen_objects

    from hysfuzz._frozen import Frozen
    from hysfuzz.controllers.iafc import Modification, Projection
    from hysfuzz.controllers.limits import ActuatorLimits

    _, objs = frozen_objects()
    inner = CTRL.replace(c=1.0, d=0.0)
    objs += [h.BoucWen(k=1.0, a=0.5), h.DeadZone(m_r=1.0, b_r=0.2, m_l=1.1, b_l=-0.3), h.Backlash(r=0.2),
             h.PrandtlIshlinskii([0.0, 0.1, 0.2], [1.0, 0.5, 0.25]),
             h.GeneralizedDuhem.backlash_like(1.0, 0.345, 3.1635),
             h.FeedForwardCompensated(inner, h.PrandtlIshlinskii.uniform(3.1635, 2.8).inverse()),
             Projection(0.05, M_g=10.0, M_f=10.0), Modification(0.1, 0.1, 0.1), ActuatorLimits(2.0, 5.0)]
    out, seen = [], set()
    for o in objs:
        if type(o).__name__ == "Design" or type(o) in seen:  # Design: a result of design(), not a constructor
            continue
        seen.add(type(o))
        args = o._init_args if isinstance(o, Frozen) else {f.name: getattr(o, f.name) for f in dataclasses.fields(o)}
        for nm, v in args.items():
            if isinstance(v, (bool, np.bool_)) or v is None:
                continue
            if isinstance(v, numbers.Real):
                bad = True
            elif isinstance(v, (np.ndarray, list, tuple)) and np.asarray(v).dtype.kind in "iuf" and np.size(v):
                a = np.asarray(v).astype(object)
                a.flat[0] = True
                bad = a.tolist()
            else:
                continue
            out.append((o, nm, bad))
    return out


def test_every_numeric_constructor_parameter_refuses_a_bool():
    """``sc.replace(u_max=True)`` was accepted while ``tau=True`` was refused: every numeric parameter goes
    through hysfuzz._validate, which refuses a bool (also one hidden in a list: ``[True, 1.0]``)."""
    import dataclasses

    from hysfuzz._frozen import Frozen

    cases = _numeric_parameters()
    names = {(type(o).__name__, nm) for o, nm, _ in cases}
    for must in [("Scenario", "u_max"), ("Scenario", "du_max"), ("Scenario", "x0"), ("Scenario", "T"),
                 ("IAFC", "k"), ("IAFC", "theta_f0"), ("IAFC", "gamma1"), ("FuzzyBasis", "widths"),
                 ("AdaptiveBackstepping", "c"), ("AdaptiveBackstepping", "Gamma"), ("BacklashLike", "alpha"),
                 ("ActuatorLimits", "u_max"), ("PrandtlIshlinskii", "p"), ("FeedForwardCompensated", "tau")]:
        assert must in names, must
    accepted = []
    for o, nm, bad in cases:
        try:
            o.replace(**{nm: bad}) if isinstance(o, Frozen) else dataclasses.replace(o, **{nm: bad})
        except ParameterError as e:
            assert "\n" not in str(e)
            continue
        accepted.append(f"{type(o).__name__}.{nm}={bad!r}")
    assert not accepted, accepted
    assert len(cases) >= 40


@pytest.mark.parametrize("kw", [dict(T=True), dict(dt=True), dict(tau=True), dict(tau_s=True), dict(rtol=True),
                                dict(atol=True), dict(max_step=True), dict(chunk=True), dict(state_bound=True),
                                dict(max_num_steps=True), dict(substeps=True), dict(x0=[True, 0.0])])
def test_simulate_refuses_a_bool_for_a_number(kw):
    with pytest.raises(ParameterError, match=next(iter(kw))):
        h.simulate(SC, "iafc", **kw)


def test_the_validators_refuse_bools_inside_arrays():
    from hysfuzz import _validate

    for fn, v in [(_validate.finite_vector, [True, 1.0]), (_validate.finite_vector, np.array([True, False])),
                  (_validate.finite_matrix, [[1.0, 0.0], [0.0, True]]), (_validate.real_array, "1"),
                  (_validate.positive_or_inf, True), (_validate.real_number, np.bool_(False))]:
        with pytest.raises(ParameterError, match="x must"):
            fn("x", v)
    assert _validate.finite_vector("x", [1, 2.5]).tolist() == [1.0, 2.5]
    assert _validate.positive_or_inf("x", float("inf")) == float("inf")


@pytest.mark.parametrize("call", [
    lambda: PLANT.to_nlsys(name=5), lambda: PLANT.to_nlsys(tau=1e-3, name=5),
    lambda: h.interop.closed_loop_nlsys(SC, name=5), lambda: PLANT.replace(name=5),
    lambda: SC.reference.replace(name=5), lambda: SC.replace(name=5),
    lambda: h.GeneralizedDuhem.backlash_like(1.0, 0.345, 3.1635).replace(name=5),
])
def test_a_name_that_is_not_a_string_is_a_parameter_error(call):
    with pytest.raises(ParameterError, match=r"^name must be a string \(got 5 of type int\)$"):
        call()


def test_state_names_must_be_strings():
    with pytest.raises(ParameterError, match=r"state_names\[1\] must be a string"):
        PLANT.replace(state_names=["x1", 2])


@pytest.mark.parametrize("widths", [1e-300, [1e-300, 1.0], [[1e-300, 1.0, 1.0], [1.0, 1.0, 1.0]],
                                    [[1.0, 1.0, 1.0], [1.0, 1e-300, 1.0]], 5e-324])
def test_too_narrow_widths_are_refused_without_a_warning(widths):
    """Refused before any arithmetic that warns; a width per set is checked set by set (the narrowest one
    1e-300 with the others 1 was accepted, with a RuntimeWarning, and gave NaN memberships at its centre)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError, match=r"widths\[\d\]=.* is too small"):
            h.FuzzyBasis([[-3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], widths=widths)
