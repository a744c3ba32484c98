"""hysfuzz.tune (#29) without a browser: the design path, the checks' refusals, the fast loop, coalescing, files."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hysfuzz
from hysfuzz import examples, simulate
from hysfuzz.errors import HysfuzzError, ParameterError
from hysfuzz.tuning import engine
from hysfuzz.tuning import tuner as tuner_mod
from hysfuzz.tuning.engine import Coalescer, FastLoop

ROOT = Path(__file__).resolve().parents[1]


def _replaced(sc, **changes):
    return sc.replace(controllers={**sc.controllers, "iafc": sc.controller("iafc").replace(**changes)})


@pytest.fixture(scope="module")
def tuner():
    return hysfuzz.tune("example1")


def _same_run(a, b):
    for nm in ("t", "x", "u", "u_cmd", "s", "omega", "z"):
        np.testing.assert_array_equal(getattr(a, nm), getattr(b, nm), err_msg=nm)


def test_set_gamma1_equals_simulate_of_the_replaced_scenario(tuner):
    tuner.set(gamma1=50)
    sc = _replaced(examples.example1(), gamma1=50.0)
    ref = simulate(sc, "iafc", mode="sampled")
    assert tuner.error is None
    _same_run(tuner.result, ref)
    assert tuner.scenario == sc
    assert tuner.result.mse() == ref.mse() != simulate(examples.example1(), "iafc", mode="sampled").mse()
    # the plotted lines hold the result's data
    ax_y, ax_u, ax_e, ax_w = tuner.figure.axes
    np.testing.assert_array_equal(ax_y.lines[1].get_xdata(), ref.t)
    np.testing.assert_array_equal(ax_y.lines[1].get_ydata(), ref.y)
    np.testing.assert_array_equal(ax_y.lines[0].get_ydata(), ref.y_ref)
    np.testing.assert_array_equal(ax_u.lines[0].get_ydata(), ref.u)
    np.testing.assert_array_equal(ax_e.lines[0].get_ydata(), ref.e)
    np.testing.assert_array_equal(ax_w.lines[0].get_xdata(), ref.u)
    np.testing.assert_array_equal(ax_w.lines[0].get_ydata(), ref.omega)
    tuner.set(gamma1=35.0)


def test_k_and_q_go_through_the_construction_path(tuner):
    # k and Q change P (28): the template takes k and P b, read from the numerically constructed IAFC
    tuner.set(k=[8.0, 2.0], Q=30.0)
    ref = simulate(_replaced(examples.example1(), k=[8.0, 2.0], Q=30.0), "iafc", mode="sampled")
    assert tuner.fast and tuner.error is None
    _same_run(tuner.result, ref)
    tuner.set(k=[10.0, 1.0], Q=50.0)
    _same_run(tuner.result, simulate(examples.example1(), "iafc", mode="sampled"))


def test_a_non_hurwitz_k_is_refused_with_the_design_checks_message(tuner):
    tuner.set(gamma1=40.0)
    last, last_sc = tuner.result, tuner.scenario
    with pytest.raises(HysfuzzError) as refused:
        examples.example1().controller("iafc").replace(k=[-1.0, 2.0])
    tuner.set(k=[-1.0, 2.0])
    assert tuner.error == str(refused.value) and "not Hurwitz" in tuner.error
    assert tuner.result is last and tuner.scenario is last_sc
    tuner.set(k=[10.0, 1.0], gamma1=35.0)
    assert tuner.error is None


def test_the_checks_are_those_of_the_design_report(tuner):
    checks = {nm: (ok, msg) for nm, ok, msg in tuner.checks}
    assert checks["Hurwitz (15)"][0] is True
    # P of example 1 is [[255, 25], [25, 5]] (paper): its eigenvalues, independently
    eig = np.linalg.eigvalsh(np.array([[255.0, 25.0], [25.0, 5.0]]))
    assert checks["P positive definite (28)"] == (True, f"eigenvalues of P {eig[0]:.4g}, {eig[1]:.4g}")
    assert checks["Assumption 1 (g of one sign)"][0] is True
    assert "projection bounds" in checks


def test_unknown_names_are_refused(tuner):
    with pytest.raises(ParameterError, match="no parameter 'gama1'.*gamma1"):
        tuner.set(gama1=3)
    with pytest.raises(ParameterError, match="k must have 2 entries"):
        tuner.set(k=[1.0, 2.0, 3.0])


def test_the_fast_loop_is_refused_when_it_does_not_reproduce_simulate(monkeypatch):
    sc = examples.example1()
    good = FastLoop(sc, "iafc", ["gamma1", "k"], 1e-3)
    assert good.ok and good.names == ["gamma1", "k", "Pb"]
    real = FastLoop.values
    monkeypatch.setattr(FastLoop, "values", lambda self, c: real(self, c) * (1 + 1e-9))
    bad = FastLoop(sc, "iafc", ["gamma1", "k"], 1e-3)
    assert not bad.ok and "did not reproduce" in bad.why


def test_the_fast_loop_applies_only_to_its_structure():
    sc = examples.example1()
    fl = FastLoop(sc, "iafc", ["gamma1"], 1e-3)
    assert fl.matches(_replaced(sc, gamma1=80.0)) and fl.matches(sc.replace(T=5.0))
    assert not fl.matches(sc.replace(u_max=5.0))
    assert not fl.matches(_replaced(sc, gamma2=2.0))


def test_coalescing_drops_intermediate_requests():
    done, drains = [], []
    c = Coalescer(done.append, start=drains.append)  # drains are run by hand: no thread, no timing
    for v in (1, 2, 3):
        c.submit(v)
    assert len(drains) == 1 and c.busy and c.pending and done == []
    drains.pop()()
    assert done == [3] and c.dropped == 2 and not c.busy and not c.pending


def test_requests_made_during_a_run_run_once_after_it():
    done, drains = [], []

    def work(v):
        done.append(v)
        if v == "first":  # the slider moves on while this run goes on
            for w in ("a", "b", "last"):
                c.submit(w)

    c = Coalescer(work, start=drains.append)
    c.submit("first")
    drains.pop()()
    assert done == ["first", "last"] and drains == [] and c.dropped == 2 and not c.busy


def test_the_slider_path_is_the_set_path(tuner):
    pytest.importorskip("ipywidgets")
    w = tuner.widget
    slider = tuner._parts["sliders"]["gamma1"]
    slider.value = 60.0
    assert tuner.wait(60)
    _same_run(tuner.result, simulate(_replaced(examples.example1(), gamma1=60.0), "iafc", mode="sampled"))
    html = tuner._parts["metrics"].value
    assert f"{tuner.result.mse():.4g}" in html
    assert w is tuner.widget
    tuner.set(gamma1=35.0)
    assert slider.value == pytest.approx(35.0)


def test_static_figure_and_why_without_widgets(tuner, monkeypatch):
    pytest.importorskip("ipywidgets")
    with_widgets = tuner._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in with_widgets
    assert tuner_mod.NO_FRONT_END in with_widgets["text/html"] and "data:image/png;base64," in with_widgets["text/html"]
    monkeypatch.setattr(tuner_mod, "widget_support", lambda: "ipywidgets is not installed (test)")
    bundle = tuner._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" not in bundle
    assert bundle["image/png"][:8] == b"\x89PNG\r\n\x1a\n"
    assert "ipywidgets is not installed (test)" in bundle["text/html"]


def test_import_hysfuzz_does_not_import_the_tuner():
    code = ("import sys, hysfuzz; assert 'ipywidgets' not in sys.modules and 'hysfuzz.tuning' not in sys.modules; "
            "assert callable(hysfuzz.tune) and 'hysfuzz.tuning' in sys.modules; print('ok')")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
    assert out.stdout.strip() == "ok", out.stderr


def test_save_writes_a_scenario_every_verb_runs(tuner, tmp_path):
    tuner.set(gamma1=50.0, T=10.0)
    path = tuner.save(tmp_path / "tuned.py")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-m", "hysfuzz", "run", f"{path}:build", "--mode", "sampled", "--json"],
                         capture_output=True, text=True, env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    rec = json.loads(out.stdout)
    assert rec["mse"] == tuner.result.mse() and rec["T"] == 10.0
    with pytest.raises(HysfuzzError, match="exists"):
        tuner.save(path)
    tuner.set(gamma1=35.0, T=20.0)


def test_save_needs_a_nameable_scenario():
    sc = examples.example1(seed=3)
    t = hysfuzz.tune(sc.replace(T=2.0))
    with pytest.raises(ParameterError, match="save needs to know how to rebuild"):
        t.save("x.py")


def test_knobs_are_log_scaled_over_decades_and_named_as_the_sweep_names_them():
    ks = {k.name: k for k in engine.knobs(examples.example1(), "iafc")}
    assert list(ks) == ["k[0]", "k[1]", "Q", "gamma1", "gamma2", "direction_band", "T", "u_max"]
    assert ks["gamma1"].log and ks["gamma1"].lo == 0.35 and ks["gamma1"].hi == 3500.0
    assert not ks["T"].log
    abc = {k.name for k in engine.knobs(examples.example1(), "abc")}
    assert {"c[0]", "gamma", "eta"} <= abc


def test_a_front_ends_echo_of_a_set_value_is_not_a_move(tuner):
    pytest.importorskip("ipywidgets")
    assert tuner.widget is not None
    slider = tuner._parts["sliders"]["gamma1"]
    tuner.set(gamma1=50.0)
    tuner.set(gamma1=45.0)
    before = tuner.result
    # the browser snaps 50 to its grid (10 ** 1.70) and sends it back after the later set: ignored
    tuner._on_slider("gamma1", {"new": 10 ** (slider.min + round((np.log10(50.0) - slider.min) / slider.step)
                                               * slider.step)})
    assert tuner.values["gamma1"] == 45.0 and tuner.result is before and not tuner._coalescer.busy
    assert slider.value == 45.0  # the slider shows the value set() gave last, not the late echo
    # a move of the user's is not an echo
    tuner._on_slider("gamma1", {"new": 10 ** 1.75})
    assert tuner.wait(60) and tuner.values["gamma1"] == 10 ** 1.75 and tuner.result is not before
    tuner.set(gamma1=35.0)


def test_the_overlay_toggle_follows_overlay(tuner):
    pytest.importorskip("ipywidgets")
    assert tuner.widget is not None
    tuner.overlay("start")
    assert tuner._parts["overlay"].value == "start"
    line = tuner.figure.axes[0].lines[2]
    assert line.get_visible() and np.array_equal(line.get_ydata(), tuner._start.y)
    tuner._parts["overlay"].value = "abc"  # the toggle moved in the panel
    abc = simulate(tuner.scenario, "abc", mode="sampled")
    assert np.array_equal(tuner.figure.axes[0].lines[2].get_ydata(), abc.y)
    tuner.overlay("none")
    assert not tuner.figure.axes[0].lines[2].get_visible()
    with pytest.raises(ParameterError, match="overlay must be one of"):
        tuner.overlay("pid")


def test_codegen_exports_the_current_design(tuner, tmp_path):
    tuner.set(gamma1=50.0, k=[8.0, 2.0])
    out = tuner.codegen(tmp_path / "c")
    manifest = json.loads((out.out_dir / "manifest.json").read_text())
    ctrl = tuner.scenario.controller("iafc")
    assert manifest["parameters"]["gamma1"] == 50.0 and manifest["parameters"]["k"] == [8.0, 2.0]
    assert manifest["parameters"]["P"] == ctrl.P.tolist()  # P of (28) for the new k, not the paper's
    assert manifest["parameters"]["P"] != [[255.0, 25.0], [25.0, 5.0]]
    tuner.set(gamma1=35.0, k=[10.0, 1.0])


def test_the_continuous_mode_runs_through_simulate():
    sc = examples.example1().replace(T=1.0)
    t = hysfuzz.tune(sc, mode="continuous")
    assert not t.fast  # no template: every run by simulate()
    t.set(gamma1=50.0)
    _same_run(t.result, simulate(_replaced(sc, gamma1=50.0), "iafc", mode="continuous"))


def test_a_failed_run_shows_simulates_message_and_keeps_the_last_result(tuner):
    from hysfuzz.errors import SimulationError

    last = tuner.result
    with pytest.raises(SimulationError) as failed:
        simulate(_replaced(examples.example1(), gamma1=1e8), "iafc", mode="sampled")
    tuner.set(gamma1=1e8)  # the template's run is not finite: simulate() runs it and locates the blow-up
    assert tuner.error == " ".join(str(failed.value).split()) and "diverged" in tuner.error
    assert tuner.result is last
    tuner.set(gamma1=35.0)
    assert tuner.error is None
