"""Adversarial tests of ``hysfuzz study hysteresis``: targets before any run, strict JSON, n/a not nan."""

from __future__ import annotations

import errno
import os
import re

import pytest
from adversarial_helpers import deny_write, fail_replace, listing, one_line_error, strict_json
from cli_helpers import invoke

import hysfuzz.study.runs as study_runs

STUDY = ["study", "hysteresis", "--mode", "sampled", "--T", "0.3", "--no-compensation", "--quiet"]


@pytest.fixture
def no_runs(monkeypatch):
    monkeypatch.setattr(study_runs, "simulate", lambda *a, **k: pytest.fail("simulated before the check"))


@pytest.mark.parametrize("case", ["under_file", "is_file", "dangling", "read_only", "huge"])
def test_refused_before_any_run(tmp_path, monkeypatch, no_runs, case):
    (tmp_path / "f").write_text("x")
    out = tmp_path / "s"
    args = [*STUDY, "--out", str(out)]
    frag = {"under_file": "is a file", "is_file": "is a file where a folder goes", "dangling": "dangling symlink",
            "read_only": os.strerror(errno.EACCES), "huge": "T/dt"}[case]
    if case == "under_file":
        args[-1] = str(tmp_path / "f" / "s")
    elif case == "is_file":
        args[-1] = str(tmp_path / "f")
    elif case == "dangling":
        out.symlink_to(tmp_path / "nowhere")
    elif case == "read_only":
        deny_write(monkeypatch, tmp_path)
    else:
        args[args.index("0.3")] = "1e9"
    one_line_error(args, frag)
    assert listing(tmp_path) == (["f", "s"] if case == "dangling" else ["f"])


def test_strict_json_and_no_nan_in_the_table(tmp_path):
    # T < 1 s: the MSE after 1 s does not exist; it is null in JSON and "n/a" in the table, never nan
    out = tmp_path / "s"
    r = invoke([*STUDY, "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    d = strict_json(r.stdout)
    assert all(run["mse_after_1s"] is None for run in d["runs"])
    strict_json((out / "hysteresis_study.json").read_text())
    r = invoke([*STUDY, "--out", str(out), "--force"])
    assert r.exit_code == 0, r.output
    assert not re.search(r"\bnan\b", r.stdout, re.IGNORECASE) and "n/a" in r.stdout
    assert listing(tmp_path) == ["s", "s/hysteresis_models.png", "s/hysteresis_study.json",
                                 "s/hysteresis_study_sampled.png"]


def test_existing_folder_needs_force_full_disk_keeps_it(tmp_path, monkeypatch):
    out = tmp_path / "s"
    out.mkdir()
    (out / "old.txt").write_text("old")
    one_line_error([*STUDY, "--out", str(out)], "not empty", "--force")
    fail_replace(monkeypatch, errno.ENOSPC)
    one_line_error([*STUDY, "--out", str(out), "--force"], os.strerror(errno.ENOSPC))
    assert listing(tmp_path) == ["s", "s/old.txt"]
