"""Tests of the ``hysfuzz design`` verb and the CLI conventions (errors, --version)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hysfuzz.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER_P = [[255.0, 25.0], [25.0, 5.0]]
PAPER_POLES = sorted([(-10 - math.sqrt(96)) / 2, (-10 + math.sqrt(96)) / 2])  # s^2 + 10 s + 1


def _run(args):
    return CliRunner().invoke(main, args)


def _poles(obj):
    return np.sort_complex([complex(re, im) for re, im in obj["poles"]])


def test_design_json():
    r = _run(["design", "--k", "10", "1", "--q", "50", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    for key in ("k", "Lambda", "P", "Q", "poles", "hurwitz", "P_positive_definite"):
        assert key in out
    assert out["k"] == [10.0, 1.0]
    np.testing.assert_allclose(out["P"], PAPER_P, atol=1e-10)
    np.testing.assert_allclose(out["Lambda"], [[0, 1], [-1, -10]])
    np.testing.assert_allclose(out["Q"], [[50, 0], [0, 50]])
    np.testing.assert_allclose(_poles(out), PAPER_POLES, rtol=1e-12)
    assert out["hurwitz"] is True and out["P_positive_definite"] is True


@pytest.mark.parametrize(
    "kargs",
    [["--k", "10", "1"], ["--k", "10", "--k", "1"], ["--k", "10,1"], ["--k=10", "1"]],
)
def test_k_spellings(kargs):
    r = _run(["design", *kargs, "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["k"] == [10.0, 1.0]


def test_design_plain_output():
    r = _run(["design", "--k", "10", "1", "--q", "50"])
    assert r.exit_code == 0, r.output
    text = r.stdout
    for piece in ("Lambda", "Q", "P", "s^2 + 10 s + 1", "-9.89898", "-0.101021",
                  "Hurwitz: yes", "P positive definite: yes", "255", "25"):
        assert piece in text


def test_design_from_poles():
    r = _run(["design", "--poles", "-1", "-2", "-3", "--json"])
    assert r.exit_code == 0, r.output
    np.testing.assert_allclose(json.loads(r.stdout)["k"], [6, 11, 6], rtol=1e-12)
    r = _run(["design", "--poles", "-1+2j", "-1-2j", "--q", "2", "--json"])
    assert r.exit_code == 0, r.output
    np.testing.assert_allclose(json.loads(r.stdout)["k"], [2, 5], rtol=1e-12)


@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_non_hurwitz_one_line_exit_2(extra):
    r = _run(["design", "--k", "-1", "1", "--q", "50", *extra])
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("hysfuzz design: error: k = [-1, 1] is not Hurwitz")
    assert "Traceback" not in r.stderr and r.stdout == ""


def test_other_library_errors_one_line():
    r = _run(["design", "--k", "10", "1", "--q", "-5"])
    assert r.exit_code == 2
    assert r.stderr.strip().splitlines() == [
        "hysfuzz design: error: Q must be positive definite: a scalar Q must be > 0 (got Q=-5)"
    ]
    r = _run(["design", "--poles", "-1+2j", "-3"])
    assert r.exit_code == 2
    assert "poles must come in complex-conjugate pairs" in r.stderr


def test_usage_errors_keep_click_behaviour():
    r = _run(["design", "--q", "50"])
    assert r.exit_code == 2
    assert "exactly one of --k and --poles" in r.stderr
    r = _run(["design", "--k", "10", "1", "--poles", "-1", "-2"])
    assert r.exit_code == 2
    r = _run(["design", "--k", "1", "x"])
    assert r.exit_code == 2
    r = _run(["design", "--k", "a"])
    assert r.exit_code == 2 and "not a number" in r.stderr


def test_version_and_help():
    r = _run(["--version"])
    assert r.exit_code == 0 and r.stdout.startswith("hysfuzz, version ")
    r = _run(["design", "--help"])
    assert r.exit_code == 0 and "--k" in r.stdout and "--poles" in r.stdout


def _subprocess(*args):
    return subprocess.run(
        [sys.executable, "-m", "hysfuzz", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=120, check=False,
    )


def test_python_m_hysfuzz_design_json():
    p = _subprocess("design", "--k", "10", "1", "--q", "50", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    np.testing.assert_allclose(out["P"], PAPER_P, atol=1e-10)
    np.testing.assert_allclose(_poles(out), PAPER_POLES, rtol=1e-12)


def test_python_m_hysfuzz_non_hurwitz():
    p = _subprocess("design", "--k", "-1", "1", "--q", "50", "--json")
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hysfuzz design: error: k = [-1, 1]")
    assert p.stdout == ""
