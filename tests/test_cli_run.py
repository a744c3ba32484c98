"""Tests of ``hysfuzz run``: MSE beside the paper's, --json, --out files that load back, --force, errors."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hysfuzz import SimulationResult, examples, simulate
from hysfuzz.cli import main

ROOT = Path(__file__).resolve().parents[1]
TABLE1_IAFC = 3.4384e-4  # paper, Table 1


def _run(args):
    return CliRunner().invoke(main, args)


def test_run_json_matches_the_library():
    r = _run(["run", "example1", "--mode", "sampled", "--T", "2", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    for key in ("example", "controller", "mode", "mse", "mse_after_1s", "wall_s"):
        assert key in out
    assert (out["example"], out["controller"], out["mode"]) == ("example1", "iafc", "sampled")
    assert out["paper_mse"] == TABLE1_IAFC
    res = simulate(examples.example1(), "iafc", mode="sampled", T=2.0, dt=1e-3)
    assert out["mse"] == pytest.approx(float(np.mean((res.r[:, 0] - res.x[:, 0]) ** 2)), rel=1e-12)
    assert out["mse_after_1s"] == pytest.approx(res.mse(after=1.0), rel=1e-12)
    assert out["ratio"] == pytest.approx(out["mse"] / TABLE1_IAFC)
    assert out["wall_s"] > 0


def test_run_text_prints_the_paper_mse_beside_ours():
    r = _run(["run", "example1", "--mode", "sampled", "--T", "1.5"])
    assert r.exit_code == 0, r.output
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("MSE (0-"))
    assert "paper (Table 1): 3.4384e-04" in line
    assert "wall time" in r.stdout
    assert "the ratio is not a comparison" in r.stderr  # 1.5 s is not the paper's 20 s horizon


def test_run_subprocess_json():
    p = subprocess.run(
        [sys.executable, "-m", "hysfuzz", "run", "example1", "--mode", "sampled", "--T", "2", "--json"],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["example"] == "example1" and math.isfinite(out["mse"]) and out["mse"] > 0


@pytest.mark.parametrize("example", sorted(examples.EXAMPLES))
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_every_example_runs_in_both_modes(example, mode):
    sc = examples.get(example)
    for ctrl in sc.controllers:
        extra = []
        if (example, ctrl, mode) == ("example3", "abc", "sampled"):
            # the ABC at the paper's gains diverges on example 3 at Ts = 1 ms (its explicit-Euler adaptation of
            # rho_hat jumps by ~8 per sample in the first transient): the CLI says so in one line, exit 2 ...
            # (without the input bound; the paper's u_s = 10 keeps it finite)
            bad = _run(["run", example, "--controller", ctrl, "--mode", mode, "--T", "1", "--json",
                        "--u-max", "inf"])
            assert bad.exit_code == 2 and "diverged" in bad.stderr and "t = " in bad.stderr
            assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
            ok = _run(["run", example, "--controller", ctrl, "--mode", mode, "--T", "1", "--json"])
            assert ok.exit_code == 0, ok.output
            assert json.loads(ok.stdout)["max_abs_u"] <= 10.0
            extra = ["--dt", "2e-4", "--u-max", "inf"]  # ... and unbounded it runs at Ts = 0.2 ms
        r = _run(["run", example, "--controller", ctrl, "--mode", mode, "--T", "1", "--json", *extra])
        assert r.exit_code == 0, r.output
        out = json.loads(r.stdout)
        assert out["mode"] == mode and out["controller"] == ctrl
        assert math.isfinite(out["mse"])
        assert out["paper_mse"] == sc.paper_mse.get(ctrl)


def test_seed_is_used_by_example1_and_noted_for_example3():
    a = json.loads(_run(["run", "example1", "--mode", "sampled", "--T", "0.5", "--json"]).stdout)
    b = json.loads(_run(["run", "example1", "--mode", "sampled", "--T", "0.5", "--seed", "1", "--json"]).stdout)
    c = simulate(examples.example1(seed=1), mode="sampled", T=0.5)
    assert b["mse"] == pytest.approx(c.mse(), rel=1e-12) and a["mse"] != b["mse"]
    out = json.loads(_run(["run", "example3", "--mode", "sampled", "--T", "0.5", "--seed", "4", "--json"]).stdout)
    assert any("takes no seed" in n for n in out["notes"])


def test_out_writes_figures_and_data_that_load_back(tmp_path):
    d = tmp_path / "res"
    r = _run(["run", "example1", "--mode", "sampled", "--T", "1", "--out", str(d), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    stem = "example1_iafc_sampled"
    expected = {f"{stem}_{k}.png" for k in ("tracking", "control", "error", "loop")} | {f"{stem}.npz", f"{stem}.csv"}
    assert {p.name for p in d.iterdir()} == expected
    assert set(out["files"]) == {"tracking", "control", "error", "loop", "npz", "csv"}
    for name in expected:
        if name.endswith(".png"):
            assert (d / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ref = simulate(examples.example1(), mode="sampled", T=1.0)
    back = SimulationResult.load(d / f"{stem}.npz")
    for k in ("t", "x", "u", "u_cmd", "s", "omega", "r", "z"):
        np.testing.assert_array_equal(getattr(back, k), getattr(ref, k))
    with open(d / f"{stem}.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == ref.t.size
    for col, arr in (("t", ref.t), ("y", ref.x[:, 0]), ("y_ref", ref.r[:, 0]), ("u", ref.u), ("omega", ref.omega)):
        np.testing.assert_array_equal([float(row[col]) for row in rows], arr)  # %.17g round-trips exactly


def test_out_refuses_to_overwrite_without_force(tmp_path):
    args = ["run", "example1", "--mode", "sampled", "--T", "0.5", "--out", str(tmp_path)]
    assert _run(args).exit_code == 0
    png = tmp_path / "example1_iafc_sampled_tracking.png"
    before = png.read_bytes()
    r = _run(args)
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hysfuzz run: error:") and "exists" in lines[0]
    assert "--force" in lines[0] and "Traceback" not in r.stderr
    assert png.read_bytes() == before
    r = _run(args + ["--force"])
    assert r.exit_code == 0, r.output
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # no temporary files left behind


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "example9"], "example must be one of"),
        (["run", "example1", "--controller", "pid"], "controller must be one of"),
        (["run", "example1", "--T", "0"], "T must be positive"),
        (["run", "example1", "--T", "-1"], "T must be positive"),
        (["run", "example1", "--T", "1", "--dt", "2"], "dt must not exceed T"),
        (["run", "example1", "--T", "1", "--dt", "0.3"], "whole number of dt steps"),
    ],
)
def test_errors_are_one_line_and_status_2(args, message, tmp_path):
    r = _run(args + ["--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hysfuzz run: error:") and message in lines[0]
    assert not (tmp_path / "o").exists()  # nothing written before the error
