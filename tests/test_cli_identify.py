"""``hysfuzz identify``: the table, the folder it writes (staged; nothing on failure), identified.py for every verb."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from cli_helpers import assert_cli_error, invoke
from identification_helpers import NAMES, TRUE, noisy

import hysfuzz as hf

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = '''
import numpy as np
import hysfuzz as hf


def build(a1=5.0, a2=1.2, alpha=1.3, B=0.3, c=2.8):
    hyst = hf.BacklashLike(alpha=alpha, B=B, c=c)
    plant = hf.Plant(2, F=lambda x, t: -a1 * x[0] - a2 * x[1], g=lambda x, t: 1.0, hysteresis=hyst, name="linear")
    basis_f = hf.FuzzyBasis.uniform([-1.0, -2.0], [1.0, 2.0], 3)
    basis_g = hf.FuzzyBasis.uniform([-1.0, -2.0], [1.0, 2.0], 3, name="eta")
    iafc = hf.IAFC.for_plant(plant, basis_f, basis_g, (10.0, 1.0), gamma1=20.0, gamma2=0.5, Q=50.0,
                             theta_f0=np.zeros(basis_f.size), theta_g0=np.ones(basis_g.size),
                             projection=hf.Projection(eps=0.2))
    return hf.Scenario(name="linear", plant=plant, reference=hf.sinusoid(0.3, 1.0), x0=[0.0, 0.0],
                       controllers={"iafc": iafc}, T=1.0)
'''


def _write_log(path, data):
    cols = ["t", "u", "y"]
    np.savetxt(path, np.column_stack([data[c] for c in cols]), delimiter=",", header=",".join(cols), comments="")


def _args(tmp_path, out, *extra):
    (tmp_path / "lin.py").write_text(SCENARIO)
    _write_log(tmp_path / "log.csv", noisy(0))
    params = [a for n in NAMES for a in ("--param", n)]
    return ["identify", str(tmp_path / "log.csv"), "--scenario", f"{tmp_path / 'lin.py'}:build", *params,
            "--out", str(out), *extra]


def test_identify_writes_the_folder_and_identified_py_runs(tmp_path):
    out = tmp_path / "ident"
    r = invoke(_args(tmp_path, out))
    assert r.exit_code == 0, r.stderr
    assert "std error" in r.stdout and "NRMSE" in r.stdout
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["report.json", "fit.png", "residuals.png", "loop.png", "identified.py"])
    rep = json.loads((out / "report.json").read_text())
    assert {"estimates", "std_errors", "correlation", "nrmse", "nrmse_validation", "status"} <= set(rep)
    for n in NAMES:
        assert abs(rep["estimates"][n] - TRUE[n]) < 3 * rep["std_errors"][n]
        assert f"{rep['estimates'][n]:.8g}" in r.stdout
    # --json prints report.json's content
    r2 = invoke(_args(tmp_path, tmp_path / "ident2", "--json"))
    assert r2.exit_code == 0, r2.stderr
    assert json.loads(r2.stdout) == json.loads((tmp_path / "ident2" / "report.json").read_text())
    # identified.py is a scenario for every verb: run it in a fresh process
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "hysfuzz", "run", f"{out / 'identified.py'}:build", "--json",
                        "--mode", "sampled", "--T", "1"], capture_output=True, text=True, cwd=tmp_path, env=env,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["example"] == "linear"
    sc = hf.scenario_loader.load_scenario(f"{out / 'identified.py'}:build")
    assert sc.plant.hysteresis.alpha == rep["estimates"]["alpha"]
    assert sc.controller("iafc").c == rep["estimates"]["c"]


def test_a_failure_writes_nothing(tmp_path):
    out = tmp_path / "ident"
    args = _args(tmp_path, out)
    bad = noisy(0)
    bad["y"] = bad["y"].copy()
    bad["y"][5] = np.nan
    _write_log(tmp_path / "log.csv", bad)
    assert_cli_error(args, "y must be finite", "sample 5")
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging folder left


def test_a_non_empty_out_is_refused_before_any_work(tmp_path):
    out = tmp_path / "ident"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert_cli_error(_args(tmp_path, out), "not empty", "--force")
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_the_examples_are_accepted(tmp_path):
    sc = hf.examples.example1()
    t = np.arange(401) * 0.01
    u = 1.5 * np.sin(2 * np.pi * 0.5 * t)
    y = hf.simulate_open_loop(sc, t, u).y + 1e-3 * np.random.default_rng(0).standard_normal(t.size)
    _write_log(tmp_path / "log.csv", {"t": t, "u": u, "y": y})
    r = invoke(["identify", str(tmp_path / "log.csv"), "--scenario", "example1", "--param", "a", "--param",
                "alpha", "--json"])
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert abs(rep["estimates"]["a"] - 1.0) < 3 * rep["std_errors"]["a"]
    assert rep["scenario"] == "example1"
    assert_cli_error(["identify", str(tmp_path / "log.csv"), "--scenario", "example1", "--param", "iafc.gamma1"],
                     "cannot identify 'iafc.gamma1'")
