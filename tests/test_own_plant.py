"""A user's own plant, end to end (#15): scenarios from files for every verb, python-control interop both ways,
metrics against hand computations, the design helpers.

The plant (tests/data/cubic_plant.py): x1' = x2, x2' = -0.5 x2 - x1^3 + (1 + 0.2 sin x1) w, backlash-like w
(alpha = 1, B = 0.345, c = 3.1635), reference 0.5 sin t + 0.3 sin 2t.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import control
import numpy as np
import pytest
from cli_helpers import assert_cli_error, invoke
from scipy.integrate import solve_ivp

import hysfuzz as hf
from hysfuzz import interop
from hysfuzz.errors import ParameterError, UserCodeError
from hysfuzz.scenario_loader import load_builder, load_scenario
from hysfuzz.simulation.result import SimulationResult

DATA = Path(__file__).resolve().parent / "data"
CUBIC = str(DATA / "cubic_plant.py")
BROKEN = str(DATA / "broken_plant.py")
ALPHA, B, C = 1.0, 0.345, 3.1635


@pytest.fixture(scope="module")
def cubic():
    return load_scenario(f"{CUBIC}:build")


# ---------------------------------------------------------------------------------------- the resolver
def test_file_module_and_example_specs_resolve(cubic):
    assert cubic.name == "cubic" and cubic.plant.n == 2 and set(cubic.controllers) == {"iafc", "abc"}
    assert load_scenario(CUBIC).name == "cubic"  # FILE.py alone means FILE.py:build
    assert load_scenario("hysfuzz.examples:example2").name == "example2"  # package.module:function
    assert load_scenario("example1", seed=3).name == "example1"
    b = load_builder(f"{CUBIC}:build")
    assert b.parameters == ["gamma1", "gamma2", "T"]
    assert b(T=2.0).T == 2.0
    with pytest.raises(ParameterError, match=r"has no parameter 'seed'"):
        b(seed=1)


def test_builder_pickles_by_its_spec():
    b = load_builder(f"{CUBIC}:build")
    src = pickle.loads(pickle.dumps(b.sweep_source()))  # what a process pool does with a sweep's source
    assert src({"gamma1": 5.0}).controller("iafc").gamma1 == 5.0


@pytest.mark.parametrize(("func", "line", "fragment"), [
    ("build", 7, "ParameterError: n must be a positive integer"),  # innermost frame of the user's file
    ("typo", 16, "NameError: name 'undefined_name' is not defined"),
])
def test_an_error_in_the_users_code_names_its_line(func, line, fragment):
    with pytest.raises(UserCodeError) as info:
        load_scenario(f"{BROKEN}:{func}")
    assert info.value.lineno == line
    assert f"broken_plant.py:{line}: {fragment}" in str(info.value)
    assert "\n" not in str(info.value)
    assert info.value.__cause__ is not None  # the original, for --debug


def test_a_syntax_error_names_its_line(tmp_path):
    bad = tmp_path / "syntax.py"
    bad.write_text("import hysfuzz\n\n\ndef build(:\n    pass\n")
    with pytest.raises(UserCodeError, match=r"syntax.py:4: SyntaxError") as info:
        load_scenario(f"{bad}:build")
    assert info.value.lineno == 4


def test_what_the_spec_names_must_exist():
    with pytest.raises(ParameterError, match="does not exist"):
        load_builder("no_such_file.py:build")
    with pytest.raises(ParameterError, match=r"has no function 'nope' \(its functions: \['build', 'helper'"):
        load_builder(f"{BROKEN}:nope")
    with pytest.raises(ParameterError, match="cannot be found"):
        load_builder("no_such_package_xyz.mod:build")
    with pytest.raises(ParameterError, match="FILE.py:FUNCTION"):
        load_builder("example7")
    with pytest.raises(UserCodeError, match="must return a hysfuzz.Scenario"):
        load_scenario(f"{BROKEN}:not_a_scenario")


# ---------------------------------------------------------------------------------------- the verbs
def test_run_json_on_the_users_plant(cubic):
    r = invoke(["run", f"{CUBIC}:build", "--T", "1", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    res = hf.simulate(cubic.replace(T=1.0), "iafc")
    assert out["example"] == "cubic" and out["paper_mse"] is None
    assert out["mse"] == pytest.approx(res.mse(), rel=1e-9)
    m = out["metrics"]
    assert m["iae"] == pytest.approx(res.metrics()["iae"], rel=1e-9)
    assert set(m) >= {"mse", "iae", "ise", "itae", "max_abs_e_after", "settling_time", "overshoot", "max_abs_u",
                      "max_abs_du"}


def test_run_passes_seed_only_to_a_builder_that_takes_one():
    r = invoke(["run", f"{CUBIC}:build", "--T", "0.5", "--seed", "2", "--json"])
    assert r.exit_code == 0, r.output
    assert any("takes no seed" in n for n in json.loads(r.stdout)["notes"])


@pytest.mark.parametrize("verb", [
    ["run"], ["codegen", "--out", "unused"], ["sweep", "--param", "iafc.gamma1", "--range", "1", "2", "--out", "x.csv"],
])
def test_every_verb_reports_a_broken_file_in_one_line(verb, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = [verb[0], f"{BROKEN}:build", *verb[1:]]
    assert_cli_error(args, "broken_plant.py:7: ParameterError", "while calling build()")


def test_study_and_design_report_a_broken_file_in_one_line(tmp_path):
    assert_cli_error(["study", "hysteresis", "--scenario", f"{BROKEN}:typo", "--out", str(tmp_path / "s")],
                     "broken_plant.py:16: NameError")
    assert_cli_error(["design", "--scenario", f"{BROKEN}:typo"], "broken_plant.py:16: NameError")


def test_debug_lets_the_traceback_through():
    r = invoke(["--debug", "run", f"{BROKEN}:build"])
    assert isinstance(r.exception, UserCodeError)
    assert isinstance(r.exception.__cause__, ParameterError)


def test_sweep_a_keyword_of_the_users_builder(tmp_path):
    out = tmp_path / "g.csv"
    r = invoke(["sweep", f"{CUBIC}:build", "--param", "gamma1", "--range", "5", "40", "--runs", "2", "--T", "0.5",
                "--out", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "2 runs (2 ok, 0 failed)" in r.stdout
    import pandas as pd

    tab = pd.read_csv(out)
    assert tab["gamma1"].tolist() == [5.0, 40.0]
    assert tab["mse"].iloc[0] != tab["mse"].iloc[1]  # the keyword reached the controller


def test_codegen_verify_on_the_users_plant(tmp_path):
    if hf.codegen.find_compiler() is None:
        pytest.skip("no C compiler found (gcc/cc/$CC)")
    r = invoke(["codegen", f"{CUBIC}:build", "--out", str(tmp_path / "gen"), "--verify", "--points", "50",
                "--T", "1", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["verify"]["ok"] is True


# ---------------------------------------------------------------------------------------- python-control
def _cubic_rhs(t, s, u, du):
    """The plant of the issue typed again by hand, with (2): an independent model of what to_nlsys returns."""
    x1, x2, w = s[0], s[1], s[2]
    ud = du(t)
    return [x2, -0.5 * x2 - x1**3 + (1 + 0.2 * np.sin(x1)) * w, ALPHA * abs(ud) * (C * u(t) - w) + B * ud]


def test_plant_nlsys_with_u_dot_as_input_equals_an_independent_integration(cubic):
    sys = cubic.plant.to_nlsys()
    assert sys.input_labels == ["u", "du"] and sys.state_labels == ["x1", "x2", "h_omega"]
    assert sys.output_labels == ["y", "w"]
    t = np.linspace(0.0, 5.0, 5001)
    U = np.vstack([np.sin(2 * t), 2 * np.cos(2 * t)])
    kw = dict(rtol=1e-10, atol=1e-12)
    resp = control.input_output_response(sys, t, U, [0.2, 0.0, 0.0], solve_ivp_kwargs=kw)
    ref = solve_ivp(_cubic_rhs, (0, 5), [0.2, 0.0, 0.0], t_eval=t, args=(lambda s: np.sin(2 * s),
                    lambda s: 2 * np.cos(2 * s)), max_step=0.01, **kw)
    # python-control interpolates U linearly between the 1-ms samples; scipy sees the exact u(t): the
    # difference is that of the interpolation, |u''| dt^2 / 8 = 4 * 1e-6 / 8 = 5e-7 in u, accumulated over 5 s
    # (measured: 1.3e-6 in y; with 10-ms samples 1.3e-4, the dt^2 scaling)
    assert np.max(np.abs(resp.outputs[0] - ref.y[0])) < 1e-5
    assert np.max(np.abs(resp.outputs[1] - ref.y[2])) < 1e-5
    assert np.max(np.abs(resp.outputs[0] - ref.y[0])) > 0  # two integrations, not one copied


def test_plant_nlsys_with_the_actuator_state(cubic):
    tau = 0.05
    sys = cubic.plant.to_nlsys(tau=tau)
    assert sys.input_labels == ["u"] and sys.state_labels[-1] == "u_a"
    t = np.linspace(0.0, 3.0, 3001)
    kw = dict(rtol=1e-10, atol=1e-12)
    resp = control.input_output_response(sys, t, np.sin(2 * t), [0.2, 0.0, 0.0, 0.0], solve_ivp_kwargs=kw)

    def rhs(tt, s):
        ua_dot = (np.sin(2 * tt) - s[3]) / tau
        return [*_cubic_rhs(tt, s[:3], lambda _t: s[3], lambda _t: ua_dot), ua_dot]

    ref = solve_ivp(rhs, (0, 3), [0.2, 0.0, 0.0, 0.0], t_eval=t, max_step=1e-3, **kw)
    assert np.max(np.abs(resp.states - ref.y)) < 1e-5  # the input's linear interpolation, as above (1.3e-6)


def test_closed_loop_nlsys_equals_the_continuous_run(cubic):
    # T = 1 s, tau = 10 ms (less stiff: RK45 finishes in a few seconds); both integrators at tight tolerances
    T, tau = 1.0, 1e-2
    res = hf.simulate(cubic, "iafc", T=T, tau=tau, rtol=1e-10, atol=1e-12)
    sys = interop.closed_loop_nlsys(cubic, "iafc", tau=tau)
    assert sys.input_labels == ["y_m", "y_m_d1", "y_m_d2"]
    resp = control.input_output_response(sys, res.t, interop.reference_inputs(cubic, res.t),
                                         interop.closed_loop_initial_state(cubic, "iafc"),
                                         solve_ivp_kwargs=dict(rtol=1e-9, atol=1e-11))
    # the stated tolerance (docs/guide/own-plant.md): |y - y_hysfuzz| < 1e-6, |u - u_hysfuzz| < 1e-4
    assert np.max(np.abs(resp.outputs[0] - res.y)) < 1e-6
    assert np.max(np.abs(resp.outputs[2] - res.u)) < 1e-4
    np.testing.assert_allclose(resp.outputs[1], res.e, atol=1e-6)
    # and it must fail for another loop: a different gain is far outside the tolerance
    other = cubic.replace(controllers={"iafc": cubic.controller("iafc").replace(gamma1=200.0)})
    res2 = hf.simulate(other, "iafc", T=T, tau=tau)
    assert np.max(np.abs(resp.outputs[0] - res2.y)) > 1e-4


def test_closed_loop_nlsys_interconnects(cubic):
    ref = control.nlsys(None, lambda t, x, u, p: [u[0], u[1], u[2]], inputs=3, outputs=["y_m", "y_m_d1", "y_m_d2"],
                        name="ref")
    loop = interop.closed_loop_nlsys(cubic, "abc")
    ic = control.interconnect([ref, loop], inplist=["ref.u[0]", "ref.u[1]", "ref.u[2]"],
                              outlist=["cubic_abc.y", "cubic_abc.e"], check_unused=False)
    assert ic.nstates == loop.nstates and ic.noutputs == 2


def test_to_timeresponse_round_trips(cubic):
    res = hf.simulate(cubic, "abc", T=0.5)
    tr = res.to_timeresponse()
    assert isinstance(tr, control.TimeResponseData)
    np.testing.assert_array_equal(tr.time, res.t)
    np.testing.assert_array_equal(tr.outputs[tr.output_labels.index("y")], res.y)
    np.testing.assert_array_equal(tr.outputs[tr.output_labels.index("e")], res.e)
    np.testing.assert_array_equal(tr.outputs[tr.output_labels.index("u")], res.u)
    np.testing.assert_array_equal(tr.outputs[tr.output_labels.index("w")], res.omega)
    np.testing.assert_array_equal(tr.states[:2], res.x.T)
    np.testing.assert_array_equal(tr.states[2:], res.z.T)
    np.testing.assert_array_equal(tr.inputs, res.r.T)
    import matplotlib

    matplotlib.use("Agg")
    tr.plot()
    import matplotlib.pyplot as plt

    plt.close("all")


def test_repr_is_short(cubic):
    res = hf.simulate(cubic, "abc", T=0.5)
    text = repr(res)
    assert len(text) < 200 and "501 points" in text and "cubic" in text and "array" not in text


# ---------------------------------------------------------------------------------------- metrics
def _known(e, u=None, T=5.0, dt=1e-3, y_ref=None):
    t = np.arange(0.0, T + dt / 2, dt)
    N = t.size
    ev = e(t)
    yr = np.ones(N) if y_ref is None else y_ref(t)
    x = np.c_[yr - ev, np.zeros(N)]
    uu = np.zeros(N) if u is None else u(t)
    return SimulationResult(t=t, x=x, u=uu, u_cmd=uu, s=np.zeros(N), omega=np.zeros(N), r=np.c_[yr, 0 * t, 0 * t],
                            z=np.zeros((N, 0)), diagnostics={}, blocks={})


def test_metrics_against_hand_computations():
    T = 5.0
    res = _known(lambda t: np.exp(-t), u=lambda t: np.sin(2 * t), T=T)
    m = res.metrics(after=1.0)
    rel = 1e-6  # trapezoidal rule on a 1-ms grid: relative error ~ dt^2 / 12
    assert m["iae"] == pytest.approx(1 - np.exp(-T), rel=rel)
    assert m["ise"] == pytest.approx((1 - np.exp(-2 * T)) / 2, rel=rel)
    assert m["itae"] == pytest.approx(1 - (T + 1) * np.exp(-T), rel=rel)
    assert m["mse"] == pytest.approx(np.mean(np.exp(-2 * res.t)), rel=1e-12)
    assert m["max_abs_e"] == pytest.approx(1.0)
    assert m["max_abs_e_after"] == pytest.approx(np.exp(-1.0), rel=1e-9)
    # y = 1 - e^-t: no overshoot, rise 10-90 % in ln 9 s, settles into 2 % at ln 50 s (to the grid step)
    assert m["overshoot"] == pytest.approx(0.0, abs=1e-9)
    assert m["rise_time"] == pytest.approx(np.log(9.0), abs=2e-3)
    assert m["settling_time"] == pytest.approx(np.log(50.0), abs=2e-3)
    assert m["e_settling_time"] == pytest.approx(np.log(50.0), abs=2e-3)
    assert m["max_abs_u"] == pytest.approx(1.0, abs=1e-6)
    assert m["max_abs_du"] == pytest.approx(2.0, rel=1e-6)  # |d/dt sin 2t| <= 2, a difference quotient of it
    with pytest.raises(AssertionError):  # the hand value of another signal must not pass
        assert m["iae"] == pytest.approx(1 - np.exp(-2 * T), rel=rel)


def test_overshoot_of_an_underdamped_response():
    z, wn = 0.3, 2.0
    wd = wn * np.sqrt(1 - z**2)
    res = _known(lambda t: np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z**2) * np.sin(wd * t)), T=20.0)
    expected = 100 * np.exp(-z * np.pi / np.sqrt(1 - z**2))  # 37.2 % for zeta = 0.3
    assert res.metrics()["overshoot"] == pytest.approx(expected, rel=1e-4)


def test_metrics_check_their_arguments():
    res = _known(lambda t: np.exp(-t))
    with pytest.raises(ParameterError, match="after must be finite and >= 0"):
        res.metrics(after=-1)
    with pytest.raises(ParameterError, match="settling_threshold"):
        res.metrics(settling_threshold=2)


# ---------------------------------------------------------------------------------------- design helpers
def test_uniform_basis_places_sets_and_widths():
    b = hf.FuzzyBasis.uniform([-1.0, -2.0], [1.0, 2.0], [5, 3])
    assert [c.tolist() for c in b.centres] == [[-1.0, -0.5, 0.0, 0.5, 1.0], [-2.0, 0.0, 2.0]]
    # neighbours cross at 0.5: at the midpoint between two centres each membership is 0.5
    for i, spacing in ((0, 0.5), (1, 2.0)):
        assert hf.gaussian(spacing / 2, 0.0, b.widths[i]) == pytest.approx(0.5, rel=1e-12)
    b2 = hf.FuzzyBasis.uniform(0.0, 1.0, 3, inputs=2, crossing=0.8)
    assert b2.n_inputs == 2 and hf.gaussian(0.25, 0.0, b2.widths[0]) == pytest.approx(0.8, rel=1e-12)
    with pytest.raises(ParameterError, match="lo must be below hi"):
        hf.FuzzyBasis.uniform(1.0, 1.0, 3)
    with pytest.raises(ParameterError, match="n must be an integer >= 2"):
        hf.FuzzyBasis.uniform(0.0, 1.0, 1)
    with pytest.raises(ParameterError, match="crossing"):
        hf.FuzzyBasis.uniform(0.0, 1.0, 3, crossing=1.0)
    with pytest.raises(ParameterError, match="same number of inputs"):
        hf.FuzzyBasis.uniform([0.0, 0.0], [1.0, 1.0, 1.0], 3)


def test_design_report_of_the_users_scenario(cubic):
    r = invoke(["design", "--scenario", f"{CUBIC}:build", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    np.testing.assert_allclose(d["P"], [[255.0, 25.0], [25.0, 5.0]], rtol=1e-12)  # k = [10, 1], Q = 50 I: (28)
    assert d["Pb"] == pytest.approx([25.0, 5.0])
    poles = sorted(complex(*p).real for p in d["poles"])
    assert poles == pytest.approx(sorted([-5 - np.sqrt(24), -5 + np.sqrt(24)]))  # roots of s^2 + 10 s + 1
    # g = 1 + 0.2 sin x1 on x1 in [-1, 1]: [1 - 0.2 sin 1, 1 + 0.2 sin 1]
    assert d["g_range"] == pytest.approx([1 - 0.2 * np.sin(1.0), 1 + 0.2 * np.sin(1.0)], rel=1e-12)
    assert d["ok"] and d["checks"]["Assumption 1 (g of one sign)"]["ok"]
    text = invoke(["design", "--scenario", f"{CUBIC}:build"]).stdout
    assert "P b = [25.,  5.]" in text and "ok   c > B (2)" in text


def test_design_report_fails_where_g_changes_sign(cubic):
    from hysfuzz.design_report import design_report

    plant = hf.Plant(2, F=lambda x, t: -x[0], g=lambda x, t: 0.5 + x[0], hysteresis=cubic.plant.hysteresis)
    sc = cubic.replace(plant=plant, controllers={"iafc": cubic.controller("iafc")}, check_gain_sign=False)
    rep = design_report(sc)
    ok, msg = rep.checks["Assumption 1 (g of one sign)"]
    assert not ok and not rep.ok and "g must stay > 0" in msg
    assert rep.g_range[0] == pytest.approx(-0.5)


def test_a_width_per_set():
    import casadi as ca

    b = hf.FuzzyBasis([[-1.0, 0.0, 1.0], [0.0, 2.0]], [[0.5, 1.0, 0.5], [1.0, 1.0]])
    x = np.array([0.3, 1.0])
    # by hand: normalised Gaussians of each input, then the grid product (C order, last input fastest)
    m1 = np.exp(-((0.3 - np.array([-1.0, 0.0, 1.0])) ** 2) / (2 * np.array([0.5, 1.0, 0.5]) ** 2))
    m2 = np.exp(-((1.0 - np.array([0.0, 2.0])) ** 2) / 2)
    np.testing.assert_allclose(b(x), np.kron(m1 / m1.sum(), m2 / m2.sum()), rtol=1e-14)
    X = ca.SX.sym("x", 2)
    np.testing.assert_allclose(np.asarray(ca.Function("f", [X], [b.symbolic(X)])(x)).ravel(), b(x), rtol=1e-14)
    # far out, the widest set of input 0 (the middle one) takes over, finite however large |x|
    np.testing.assert_array_equal(b([1e300, -1e300]), [0, 0, 1, 0, 0, 0])
    assert [w.tolist() for w in b.set_widths] == [[0.5, 1.0, 0.5], [1.0, 1.0]]
    assert "widths=[[0.5, 1, 0.5], [1, 1]]" in repr(b)
    # equal widths per set are the one-width basis, bit for bit
    same = hf.FuzzyBasis([[-1.0, 0.0, 1.0], [0.0, 2.0]], [[0.7, 0.7, 0.7], [1.3, 1.3]])
    ref = hf.FuzzyBasis([[-1.0, 0.0, 1.0], [0.0, 2.0]], [0.7, 1.3])
    pts = np.random.default_rng(0).normal(scale=3.0, size=(50, 2))
    np.testing.assert_array_equal(same(pts), ref(pts))
    np.testing.assert_array_equal(same.widths, [0.7, 1.3])
    assert same.key == ref.key
    # the value key tells per-set widths apart (same per-input maxima, other widths: another basis)
    other = hf.FuzzyBasis([[-1.0, 0.0, 1.0], [0.0, 2.0]], [[0.6, 1.0, 0.6], [1.0, 1.0]])
    assert other.key != b.key and other != b
    with pytest.raises(ParameterError, match=r"widths\[0\] must have one width per set of input 0, 3"):
        hf.FuzzyBasis([[-1.0, 0.0, 1.0], [0.0, 2.0]], [[0.5, 1.0], [1.0, 1.0]])
    with pytest.raises(ParameterError, match="widths must be finite and > 0"):
        hf.FuzzyBasis([[-1.0, 0.0, 1.0], [0.0, 2.0]], [[0.5, -1.0, 0.5], [1.0, 1.0]])
    with pytest.raises(ParameterError, match="one list of widths per input, 2"):
        hf.FuzzyBasis([[-1.0, 0.0, 1.0], [0.0, 2.0]], [[0.5, 1.0, 0.5]])
