"""hysfuzz.simulate_open_loop and hysfuzz.identify against logs made by scipy, not by hysfuzz
(:mod:`identification_helpers`; the nonlinear plant's reference here by ``solve_ivp`` per sample)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from identification_helpers import (
    NAMES,
    NOISE,
    TRUE,
    TS,
    N,
    backlash_dwdu,
    bouc_wen_truth,
    build,
    jump,
    make_input,
    noisy,
    truth,
)
from scipy.integrate import solve_ivp

import hysfuzz as hf
from hysfuzz.errors import IdentificationError, ParameterError
from hysfuzz.identification import identified_scenario


# ------------------------------------------------------------------------------- the forced response
def _cubic_scipy(t, u, x0, alpha, B, c):
    """The own-plant page's cubic plant, x2' = -0.5 x2 - x1^3 + (1 + 0.2 sin x1) w, by solve_ivp per sample."""
    dwdu = backlash_dwdu(alpha, B, c)
    x = np.zeros((t.size, 2))
    x[0] = x0
    w = np.zeros(t.size)
    wk, u_prev = 0.0, 0.0
    for k in range(t.size):
        wk = jump(wk, u_prev, u[k], dwdu)
        w[k], u_prev = wk, u[k]
        if k + 1 < t.size:
            sol = solve_ivp(lambda _, z, wk=wk: [z[1], -0.5 * z[1] - z[0] ** 3 + (1 + 0.2 * np.sin(z[0])) * wk],
                            (t[k], t[k + 1]), x[k], rtol=1e-12, atol=1e-14)
            x[k + 1] = sol.y[:, -1]
    return x, w


def _cubic(alpha=1.0, B=0.345, c=3.1635):
    return hf.Plant(2, F=lambda x, t: -0.5 * x[1] - x[0] ** 3, g=lambda x, t: 1 + 0.2 * ca.sin(x[0]),
                    hysteresis=hf.BacklashLike(alpha, B, c), name="cubic")


def test_open_loop_sampled_matches_scipy_of_2_and_the_plant():
    t, u = make_input(200, 0.01)
    x_ref, w_ref = _cubic_scipy(t, u, [0.2, 0.0], 1.0, 0.345, 3.1635)
    res = hf.simulate_open_loop(_cubic(), t, u, x0=[0.2, 0.0], omega0=0.0, u0=0.0)
    assert np.max(np.abs(res.w - w_ref)) < 1e-9
    assert np.max(np.abs(res.x - x_ref)) < 1e-8  # RK4 with 4 steps per 10 ms sample
    assert np.array_equal(res.y, res.x[:, 0])
    # the comparison can fail: a plant with another alpha is far outside the tolerance
    wrong = hf.simulate_open_loop(_cubic(alpha=1.1), t, u, x0=[0.2, 0.0], omega0=0.0, u0=0.0)
    assert np.max(np.abs(wrong.x - x_ref)) > 1e-4


def test_open_loop_continuous_mode_matches_scipy_with_linear_interpolation():
    t, u = make_input(100, 0.01)
    alpha, B, c = 1.0, 0.345, 3.1635
    z = np.array([0.2, 0.0, c * u[0]])
    out = [z]
    for k in range(t.size - 1):
        du = (u[k + 1] - u[k]) / (t[1] - t[0])

        def rhs(tt, s, k=k, du=du):
            uu = u[k] + du * (tt - t[k])
            wdot = alpha * abs(du) * (c * uu - s[2]) + B * du  # (2)
            return [s[1], -0.5 * s[1] - s[0] ** 3 + (1 + 0.2 * np.sin(s[0])) * s[2], wdot]

        z = solve_ivp(rhs, (t[k], t[k + 1]), z, rtol=1e-12, atol=1e-14).y[:, -1]
        out.append(z)
    ref = np.array(out)
    res = hf.simulate_open_loop(_cubic(), t, u, x0=[0.2, 0.0], omega0=c * u[0], mode="continuous")
    assert np.max(np.abs(res.x - ref[:, :2])) < 1e-7  # CVODES at rtol 1e-10 against scipy at 1e-12
    assert np.max(np.abs(res.w - ref[:, 2])) < 1e-7
    sampled = hf.simulate_open_loop(_cubic(), t, u, x0=[0.2, 0.0], omega0=c * u[0], u0=u[0])
    assert np.max(np.abs(sampled.h - res.h)) < 1e-7  # rate independence: the same hysteresis state at the samples
    assert np.max(np.abs(sampled.x - res.x)) > 1e-6  # held w against w moving within the sample


@pytest.mark.parametrize("bad, match", [
    (dict(u=np.ones(5)), "same length"),
    (dict(t=np.r_[0.0, 0.1, 0.1, 0.3]), "strictly increasing"),
    (dict(t=np.r_[0.0, 0.1, 0.2, 0.35]), "evenly sampled"),
    (dict(u=np.r_[0.0, np.nan, 1.0, 2.0]), "u must be finite"),
])
def test_open_loop_refuses_badmake_input(bad, match):
    args = {"t": np.arange(4) * 0.1, "u": np.arange(4.0), **bad}
    with pytest.raises(ParameterError, match=match):
        hf.simulate_open_loop(_cubic(), args["t"], args["u"])


# ------------------------------------------------------------------------------------- identification
def test_every_estimate_within_three_standard_errors_of_thetruth():
    res = hf.identify(noisy(0), build, NAMES)
    assert res.status == "Solve_Succeeded"
    for n in NAMES:
        assert abs(res.estimates[n] - TRUE[n]) < 3 * res.std_errors[n], (n, res.estimates[n], res.std_errors[n])
        assert res.std_errors[n] < 0.05 * TRUE[n]  # informative, not vacuous
    # the residual is the noise: NRMSE about NOISE / std(y), and white
    assert res.nrmse == pytest.approx(NOISE / np.std(res.y[: res.n_estimation]), rel=0.2)
    assert res.whiteness["white"]
    assert not res.notes
    assert set(res.report()) >= {"estimates", "std_errors", "correlation", "nrmse", "nrmse_validation", "status"}
    assert res.correlation.shape == (5, 5) and np.allclose(np.diag(res.correlation), 1.0)


def test_the_95_percent_intervals_cover_the_truth_in_85_percent_of_20_seeds():
    hits = dict.fromkeys(NAMES, 0)
    est = {n: [] for n in NAMES}
    se = {n: [] for n in NAMES}
    for seed in range(20):
        res = hf.identify(noisy(100 + seed), build, NAMES)
        for n in NAMES:
            lo, hi = res.interval(n)
            hits[n] += lo <= TRUE[n] <= hi
            est[n].append(res.estimates[n])
            se[n].append(res.std_errors[n])
    assert all(h >= 17 for h in hits.values()), hits
    # and the intervals are not merely wide: the standard error is the spread of the estimates over the seeds
    # (a factor 0.6-1.6 allows for 20 draws: the sample std of 20 normals lies within it with ~99 % probability)
    for n in NAMES:
        ratio = np.std(est[n], ddof=1) / np.mean(se[n])
        assert 0.6 < ratio < 1.6, (n, ratio)


def test_a_wrong_model_fits_worse_and_leaves_a_coloured_residual_which_the_report_says():
    # a passive Bouc-Wen loop runs clockwise, the backlash-like loop (alpha > 0) counter-clockwise: the best
    # backlash-like fit has no loop at all (c = B or alpha = 0: on a constraint), and the report says all three
    right = hf.identify(noisy(0), build, NAMES)  # (seed 1's noise fails the 5 % test: p = 0.03)
    wrong = hf.identify(noisy(0, bouc_wen_truth()), build, NAMES)
    assert wrong.nrmse_validation > 5 * right.nrmse_validation
    assert right.whiteness["white"] and not wrong.whiteness["white"]
    notes = wrong.report()["notes"]
    assert any("not white" in n for n in notes)
    assert any("lies on the constraint" in n for n in notes)
    assert any("NOT white" in line for line in wrong.lines())
    assert all(np.isnan(v) for v in wrong.std_errors.values())
    assert not right.notes
    # the same Bouc-Wen data fitted with the Bouc-Wen model: the truth within 3 standard errors, a white residual
    bw = hf.identify(noisy(0, bouc_wen_truth()), bouc_wen_build, ["a1", "a2", "k", "a", "beta", "gamma"])
    truth_bw = {"a1": TRUE["a1"], "a2": TRUE["a2"], "k": 3.0, "a": 0.3, "beta": 0.5, "gamma": 0.5}
    for n, v in truth_bw.items():
        assert abs(bw.estimates[n] - v) < 3 * bw.std_errors[n], n
    assert bw.whiteness["white"] and 5 * bw.nrmse_validation < wrong.nrmse_validation


def bouc_wen_build(a1=5.0, a2=1.2, k=2.5, a=0.4, beta=0.6, gamma=0.4):
    """The linear plant with a Bouc-Wen input stage (A = 1, n = 1), start values off by 15-30 %."""
    hyst = hf.BoucWen(k=k, a=a, A=1.0, beta=beta, gamma=gamma)
    plant = hf.Plant(2, F=lambda x, t: -a1 * x[0] - a2 * x[1], g=lambda x, t: 1.0, hysteresis=hyst, name="bw")
    return hf.Scenario(name="bw", plant=plant, reference=hf.sinusoid(0.5, 1.0), x0=[0.0, 0.0], T=1.0)


def test_the_scenario_with_the_estimates():
    res = hf.identify(noisy(2), build, NAMES)
    hy = res.scenario.plant.hysteresis
    assert (hy.alpha, hy.B, hy.c) == (res.estimates["alpha"], res.estimates["B"], res.estimates["c"])
    sim = hf.simulate_open_loop(res.scenario, res.t, res.u)
    assert np.allclose(sim.y, res.y_sim, atol=1e-12)
    # example 1: its IAFC's c and d follow the identified hysteresis
    sc = identified_scenario("example1", {"a": 1.2, "alpha": 1.1, "c": 3.0, "B": 0.3})
    iafc = sc.controller("iafc")
    assert (iafc.c, iafc.d) == (3.0, pytest.approx((3.0 - 0.3) / 1.1))
    assert sc.plant.hysteresis.parameters == {"alpha": 1.1, "B": 0.3, "c": 3.0}


def test_names_are_the_sweeps_plus_the_hysteresis_parameters():
    t, u, _, _ = truth()
    sc = hf.examples.example1()
    y = hf.simulate_open_loop(sc.replace(x0=[0.0, 0.0]), t, u).y
    data = {"t": t, "u": u, "y": y + NOISE * np.random.default_rng(7).standard_normal(t.size)}
    base = identified_scenario("example1", {"x0[0]": 0.0})
    res = hf.identify(data, base, ["alpha", "x0[1]"], validation=0.2)
    assert abs(res.estimates["alpha"] - 1.0) < 3 * res.std_errors["alpha"]
    for bad, match in [("iafc.gamma1", "neither a keyword"), ("x0", "x0\\[i\\]"), ("u0", "u0 is the input"),
                       ("x0[2]", "2 states"), ("zeta", "neither a keyword")]:
        with pytest.raises(ParameterError, match=match):
            hf.identify(data, "example1", ["a", bad])
    with pytest.raises(ParameterError, match="twice"):
        hf.identify(data, "example1", ["a", "plant.a"][:1] * 2)


# ------------------------------------------------------------------------------------------- refusals
def _data(**change):
    d = noisy(3)
    d.update(change)
    return d


@pytest.mark.parametrize("change, match", [
    (dict(y=np.r_[np.nan, noisy(3)["y"][1:]]), "y must be finite"),
    (dict(u=noisy(3)["u"][:-1]), "u must have as many samples as t"),
    (dict(t=noisy(3)["t"][::-1]), "strictly increasing"),
    (dict(t=np.r_[0.0, np.cumsum(np.full(N, TS)) * (1 + 1e-3 * (np.arange(N) % 2 == 0))]), "evenly sampled"),
    (dict(u=np.full(N + 1, 0.5)), "u must not be constant"),
    (dict(x7=np.zeros(3)), "as many samples"),
    (dict(q=np.zeros(N + 1)), "unknown column"),
])
def test_bad_data_is_refused(change, match):
    with pytest.raises(ParameterError, match=match):
        hf.identify(_data(**change), build, NAMES)


def test_an_input_that_never_reverses_is_refused_naming_the_unexcited_parameters():
    t = np.arange(N + 1) * TS
    u = 2.0 * t / t[-1]
    with pytest.raises(ParameterError, match="u never reverses: alpha, B"):
        hf.identify({"t": t, "u": u, "y": np.sin(t)}, build, ["a1", "alpha", "B"])


def test_parameters_that_cannot_be_told_apart_are_named():
    # x2' = ... + b w with w = c u + d(u): only b c, b B and alpha reach y
    with pytest.raises(ParameterError, match="cannot tell b, c, B apart"):
        hf.identify(noisy(4), build, ["b", "alpha", "c", "B"])


def test_ipopt_failure_names_its_status_and_the_iterate():
    with pytest.raises(IdentificationError, match="Maximum_Iterations_Exceeded after 1 iterations; the iterate "
                                                  "reached: a1="):
        hf.identify(noisy(5), build, NAMES, max_iter=1)


def test_the_constraints_agree_with_the_constructors():
    good = {"alpha": 1.0, "B": 0.345, "c": 3.1635}
    assert all(e > 0 for _, e in hf.BacklashLike(**good).constraints(good))
    for bad in ({"alpha": -1.0}, {"B": -0.1}, {"c": 0.3}):
        v = {**good, **bad}
        assert any(e <= 0 for _, e in hf.BacklashLike(**good).constraints(v))
        if bad != {"alpha": -1.0}:  # the class accepts a clockwise alpha < 0; the paper (and identify) do not
            with pytest.raises(ParameterError):
                hf.BacklashLike(**v)
    bw = {"k": 3.0, "a": 0.3, "A": 1.0, "beta": 0.5, "gamma": 0.5, "n": 1.0}
    model = hf.BoucWen(**bw)
    assert min(e for _, e in model.constraints(bw)) >= 0
    for bad in ({"k": -1.0}, {"a": 1.2}, {"A": -1.0}, {"beta": 0.1, "gamma": 0.4}, {"n": 0.5}):
        v = {**bw, **bad}
        assert any(e <= 0 for _, e in model.constraints(v))
        with pytest.raises(ParameterError):
            hf.BoucWen(**v)


def test_measured_states_enter_the_fit():
    t, u, x, _ = truth()
    data = {**noisy(6), "x2": x[:, 1] + NOISE * np.random.default_rng(16).standard_normal(t.size)}
    with_x2 = hf.identify(data, build, NAMES)
    y_only = hf.identify(noisy(6), build, NAMES)
    for n in NAMES:
        assert abs(with_x2.estimates[n] - TRUE[n]) < 3 * with_x2.std_errors[n]
    assert sum(with_x2.std_errors.values()) < sum(y_only.std_errors.values())


def test_a_parameter_the_model_needs_as_a_number_is_refused():
    with pytest.raises(ParameterError, match="cannot identify n: BoucWen's update branches on their values"):
        hf.identify(noisy(0), bouc_wen_build, ["n"])  # Bouc-Wen's |z|^n is written for n = 1 as a special case


def test_a_builder_keyword_that_does_not_reach_the_model_is_refused():
    def horizon_build(T=1.0, alpha=1.0):
        sc = build(alpha=alpha)
        return sc.replace(T=float(T))

    with pytest.raises(ParameterError, match="cannot identify 'T': the builder takes only numbers for T"):
        hf.identify(noisy(0), horizon_build, ["T"])
    res = hf.identify(noisy(0), horizon_build, ["alpha"])  # passed on to BacklashLike(alpha=...): found
    assert res.names == ["alpha"]


def test_excitation_signals():
    t = np.arange(2001) * 1e-3
    A = hf.excitation.reversal_amplitude(2.0, depth=0.95)
    assert A == pytest.approx(-np.log(0.05) / 4.0)
    u = hf.excitation.multisine(t, [1.0, 3.0, 7.0], A, offset=0.5)
    assert np.max(np.abs(u - 0.5)) == pytest.approx(A)
    assert hf.excitation.reversals(u) >= 2 * 7 - 2  # the highest tone reverses twice a period
    c = hf.excitation.chirp(t, 1.0, 5.0, 0.7)
    assert np.max(np.abs(c)) <= 0.7 and hf.excitation.reversals(c) == hf.identification.LogData(
        t=t, u=c, y=c).reversals
    for bad in (dict(frequencies=[600.0]), dict(frequencies=[-1.0]), dict(amplitude=0.0)):
        with pytest.raises(ParameterError):
            hf.excitation.multisine(t, **{"frequencies": [1.0], "amplitude": 1.0, **bad})
    with pytest.raises(ParameterError, match="depth"):
        hf.excitation.reversal_amplitude(1.0, depth=1.0)


def test_an_unknown_the_output_does_not_feel_is_named():
    def faint(a1=4.0, k=1.0):  # k reaches F, scaled far below anything the log can show
        plant = hf.Plant(2, F=lambda x, t: -a1 * x[0] - 1.5 * x[1] + 1e-300 * k, g=lambda x, t: 1.0,
                         hysteresis=hf.BacklashLike(1.0, 0.345, 3.1635))
        return hf.Scenario(name="faint", plant=plant, reference=hf.sinusoid(0.5, 1.0), x0=[0.0, 0.0], T=1.0)

    with pytest.raises(ParameterError, match="cannot identify k: the output does not depend on it at the start"):
        hf.identify(noisy(0), faint, ["a1", "k"])
