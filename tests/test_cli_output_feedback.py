"""``hysfuzz run --measure y ... --observer KIND`` and the design check of a scenario with an observer (#24)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import assert_cli_error, invoke

import hysfuzz
from hysfuzz.design_report import OBSERVER_FACTOR, design_report
from hysfuzz.estimation import HighGainObserver, LevantDifferentiator, LuenbergerObserver, Sensor

FB = ["--measure", "y", "--noise", "1e-4", "--quantum", "1e-4", "--delay", "1", "--observer", "high-gain",
      "--observer-eps", "0.003"]


def test_run_json_adds_the_estimation_and_keeps_every_key():
    plain = invoke(["run", "example1", "--mode", "sampled", "--T", "0.5", "--json"])
    fb = invoke(["run", "example1", "--mode", "sampled", "--T", "0.5", "--json", *FB])
    assert plain.exit_code == 0 and fb.exit_code == 0, fb.output
    a, b = json.loads(plain.stdout), json.loads(fb.stdout)
    assert set(a) <= set(b) and set(b) - set(a) == {"estimation"}
    assert set(a["metrics"]) == set(b["metrics"])
    # the library's run with the same keywords gives the same numbers
    sc = hysfuzz.examples.example1().output_feedback(noise=1e-4, quantum=1e-4, delay=1, observer="high-gain",
                                                     observer_eps=0.003)
    res = hysfuzz.simulate(sc, mode="sampled", T=0.5)
    np.testing.assert_allclose(b["estimation"]["rms"], res.estimation_rms, rtol=1e-12)
    assert b["estimation"]["sensor"] == {"measured": "y", "noise_std": 1e-4, "quantum": 1e-4, "delay": 1, "seed": 0}
    assert b["estimation"]["observer"]["name"] == "high-gain" and b["estimation"]["observer"]["eps"] == 0.003
    assert b["mse"] == pytest.approx(res.mse(), rel=1e-12)


def test_run_text_prints_the_estimation_error():
    r = invoke(["run", "example1", "--mode", "sampled", "--T", "0.3", *FB])
    assert r.exit_code == 0, r.output
    assert "RMS estimation error:" in r.stdout


@pytest.mark.parametrize("args, fragments", [
    (["--noise", "1e-4"], ("noise", "--measure y")),
    (["--observer", "levant"], ("observer", "--measure y")),
    (["--measure", "y"], ("needs an observer",)),
    (["--measure", "y", "--observer", "levant", "--observer-eps", "0.1"], ("levant_L",)),
    (["--measure", "y", "--observer", "high-gain", "--observer-eps", "0"], ("eps must be positive",)),
    (["--measure", "y", "--observer", "high-gain", "--noise", "-1"], ("noise_std must be non-negative",)),
    (["--measure", "y", "--observer", "high-gain", "--quantum", "-1"], ("quantum must be non-negative",)),
    (["--measure", "y", "--observer", "high-gain", "--delay", "-2"], ("delay",)),
])
def test_run_refuses_bad_output_feedback_in_one_line(args, fragments):
    assert_cli_error(["run", "example1", "--mode", "sampled", "--T", "0.1", *args], *fragments)


def test_run_with_the_kalman_observer():
    """``--observer kalman``: its gain from the sensor's noise and quantum at the run's dt (here 2 ms)."""
    r = invoke(["run", "example1", "--mode", "sampled", "--T", "0.2", "--dt", "2e-3", "--json", "--measure", "y",
                "--noise", "1e-4", "--quantum", "1e-4", "--observer", "kalman"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["estimation"]["observer"]["name"] == "kalman"
    assert d["estimation"]["observer"]["R"] == pytest.approx(1e-8 + 1e-8 / 12, rel=1e-15)
    assert d["estimation"]["observer"]["sample_time"] == 2e-3
    sc = hysfuzz.examples.example1().output_feedback(noise=1e-4, quantum=1e-4, observer="kalman", sample_time=2e-3)
    np.testing.assert_allclose(d["estimation"]["rms"], hysfuzz.simulate(sc, mode="sampled", T=0.2, dt=2e-3)
                               .estimation_rms, rtol=1e-12)
    assert_cli_error(["run", "example1", "--mode", "sampled", "--T", "0.1", "--measure", "y", "--observer", "kalman"],
                     "noisy or quantized sensor")


def test_continuous_mode_runs_output_feedback():
    r = invoke(["run", "example1", "--T", "0.2", "--json", "--measure", "y", "--observer", "high-gain"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["mode"] == "continuous" and len(d["estimation"]["rms"]) == 2


def test_design_report_gives_the_observer_poles_and_the_speed_advice():
    sc = hysfuzz.examples.example1()
    assert "observer" not in design_report(sc).to_dict()
    fast = design_report(sc.replace(sensor=Sensor(), observer=HighGainObserver(2, eps=0.003)))
    d = fast.to_dict()
    np.testing.assert_allclose(np.array(d["observer"]["poles"])[:, 0], [-1 / 0.003] * 2, rtol=1e-9)
    ok, msg = fast.advice["observer faster than the error dynamics"]
    # error poles of s^2 + 10 s + 1: -5 +- sqrt(24); the fastest is 9.899, and 333 >= 5 x 9.899
    assert ok and f"{5 + np.sqrt(24):.4g}" in msg
    slow = design_report(sc.replace(sensor=Sensor(), observer=LuenbergerObserver(2, poles=[-40.0, -45.0])))
    ok, msg = slow.advice["observer faster than the error dynamics"]
    assert not ok and 40 < OBSERVER_FACTOR * (5 + np.sqrt(24))  # 40 < 49.5: must fail
    assert any(line.startswith("observer luenberger: poles -45, -40") for line in slow.lines())
    lev = design_report(sc.replace(sensor=Sensor(), observer=LevantDifferentiator(2)))
    assert lev.to_dict()["observer"]["poles"] is None


def test_design_verb_reports_the_observer(tmp_path):
    f = tmp_path / "fb.py"
    f.write_text("import hysfuzz\n\ndef build():\n    return hysfuzz.examples.example1().output_feedback("
                 "observer='high-gain', observer_eps=0.003)\n")
    r = invoke(["design", "--scenario", f"{f}:build"])
    assert r.exit_code == 0, r.output
    assert "observer high-gain: poles -333.333, -333.333" in r.stdout
    assert "observer faster than the error dynamics" in r.stdout


@pytest.mark.parametrize("options", [["--observer", "high-gain"], ["--measure", "y", "--observer", "levant"],
                                     ["--noise", "1e-4"], ["--delay", "0"]])
def test_codegen_takes_the_options_and_refuses_them_before_writing(tmp_path, options):
    """codegen has the output-feedback options (the same decorator as run and sweep) and refuses any one given,
    in one line naming the reason, before anything is written."""
    out = tmp_path / "g"
    line = assert_cli_error(["codegen", "example1", "--out", str(out), *options],
                            "the C export does not carry an observer yet: docs/output-feedback.md")
    assert line.startswith(f"hysfuzz codegen: error: {options[0]} (output feedback)")
    assert not out.exists()
    r = invoke(["codegen", "--help"])
    assert all(opt in r.stdout for opt in ("--measure", "--observer", "--noise-seed"))
