"""The hysteresis robustness study (#9): library, figures and the `hysfuzz study hysteresis` verb."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.figure import Figure

from hysfuzz import examples
from hysfuzz.cli import main
from hysfuzz.errors import OutputExistsError, ParameterError
from hysfuzz.study.plots import model_loop_figure, save_figure, study_figure
from hysfuzz.study.runs import _assumption_measures, hysteresis_study, study_models


def test_study_models_share_the_nominal_slope_and_displacement():
    models = study_models()
    c, rho = 3.1635, (3.1635 - 0.345) / 1.0
    for nm, m in models.items():
        assert m.slope == pytest.approx(c), nm
        if nm == "duhem":  # asymmetric: 1.5 rho rising, 0.5 rho falling (same mean width)
            assert m.displacement_bound == pytest.approx(1.5 * rho)
        else:
            assert m.displacement_bound == pytest.approx(rho), nm


def test_assumption_measures_on_constructed_paths():
    u = np.concatenate([np.linspace(0, 2, 50), np.linspace(2, -1, 60)[1:]])
    s = np.concatenate(([0.0], np.sign(np.diff(u))))
    c, rho = 2.0, 0.5
    d_rms, agree = _assumption_measures(u, c * u - s * rho, c, rho)  # Assumption 2 exactly
    assert d_rms == pytest.approx(0.0, abs=1e-14) and agree == 1.0
    d_rms, agree = _assumption_measures(u, c * u + s * rho, c, rho)  # the opposite sense (a clockwise loop)
    assert d_rms == pytest.approx(2.0 * np.sqrt(np.mean(s**2))) and agree == 0.0


def test_study_runs_and_reports(tmp_path):
    st = hysteresis_study(models=["backlash_like", "bouc_wen", "prandtl_ishlinskii"], modes=("sampled",), T=2.0)
    names = [(r.model, r.controller) for r in st.runs]
    assert ("prandtl_ishlinskii", "iafc_ff") in names and ("bouc_wen", "iafc") in names
    assert all(r.status == "ok" for r in st.runs)
    # measured with the ABC, whose input does not chatter (the IAFC's sampled u still reverses often, which blurs
    # the measure): Assumption 2 holds on the paper's model and fails on Bouc-Wen (about half the samples)
    assert st.run("backlash_like", "abc", "sampled").sign_agreement > 0.9
    assert st.run("bouc_wen", "abc", "sampled").sign_agreement < 0.6
    text = st.table()
    assert "bouc_wen" in text and "iafc_ff" in text
    d = json.loads(json.dumps(st.to_dict()))
    assert d["models"]["bouc_wen"]["class"] == "BoucWen"
    fig = study_figure(st)
    assert isinstance(fig, Figure)
    p = save_figure(fig, tmp_path / "s.png")
    assert p.stat().st_size > 1000
    with pytest.raises(OutputExistsError):
        save_figure(fig, p)


def test_study_validation():
    with pytest.raises(ParameterError, match="unknown model"):
        hysteresis_study(models=["nope"])
    with pytest.raises(ParameterError, match="mode"):
        hysteresis_study(models=["backlash"], modes=("fast",))
    with pytest.raises(ParameterError, match="whole number of dt steps"):  # before any run
        hysteresis_study(models=["backlash"], T=1.0, dt=0.3)


def test_study_dt_is_the_runs_sample_time():
    res = hysteresis_study(models=["backlash"], modes=("sampled",), T=0.1, dt=0.01, compensate=False)
    # T / dt = 10 steps: 11 samples from 0 to 0.1 s
    assert res.dt == 0.01 and res.to_dict()["dt"] == 0.01
    assert all(len(r.t) == 11 and r.t[1] == pytest.approx(0.01) for r in res.runs)


def test_model_loop_figure():
    m = study_models()["prandtl_ishlinskii"]
    assert isinstance(model_loop_figure(m, study_models()["backlash_like"]), Figure)


def test_cli_study_hysteresis(tmp_path):
    out = tmp_path / "out"
    args = ["study", "hysteresis", "--out", str(out), "--mode", "sampled", "--T", "0.2"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert "dead_zone" in r.output and "MSE" in r.output
    for f in ("hysteresis_study_sampled.png", "hysteresis_models.png", "hysteresis_study.json"):
        assert (out / f).exists()
    r2 = CliRunner().invoke(main, args)
    assert r2.exit_code == 2 and "exists" in r2.output
    r3 = CliRunner().invoke(main, args + ["--force", "--json", "--no-compensation"])
    assert r3.exit_code == 0
    runs = json.loads(r3.output.strip().splitlines()[-1])["runs"]
    assert {x["controller"] for x in runs} == set(examples.example1().controllers)
