"""Adversarial tests of ``hysfuzz reproduce`` / :func:`hysfuzz.reproduction.reproduce`: complete folders or none.

The folder is built in a staging folder under a lock and renamed into place: a second writer is refused, an
interrupted ``--force`` leaves the old folder intact, leftovers of a killed run are cleaned by the next one.
Runs are cheap (example 1, sampled, T = 0.05 s); refusals happen before any simulation.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys

import pytest
from adversarial_helpers import dead_pid, deny_write, fail_replace, listing, one_line_error, strict_json
from cli_helpers import invoke

from hysfuzz import _preflight
from hysfuzz.errors import OutputExistsError, OutputLockedError
from hysfuzz.reproduction import reproduce

QUICK = dict(progress=False, examples=["example1"], T=0.05, mode="sampled")


def _first(out):
    rep = reproduce(out=out, **QUICK)
    return rep, {p.name: p.read_bytes() for p in out.iterdir()}


def test_second_writer_is_refused_naming_the_lock(tmp_path):
    out = tmp_path / "results"
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        _preflight.lock_path(out).write_text(f"{holder.pid}\n")  # a live process holds the lock
        one_line_error(["reproduce", "--out", str(out), "--T", "0.05", "--mode", "sampled", "--quiet"],
                              "being written by process", ".results.hysfuzz-lock")
        with pytest.raises(OutputLockedError, match="lock"):
            reproduce(out=out, **QUICK)
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()


def test_two_concurrent_runs_the_second_refused(tmp_path):
    out = tmp_path / "results"
    with _preflight.staged_folder(out, name="out", force=False):  # the first writer, mid-run
        with pytest.raises(OutputLockedError, match=r"\.results\.hysfuzz-lock"):
            reproduce(out=out, **QUICK)
    assert listing(tmp_path) == ["results"] and listing(out) == []


def test_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "results"
    _preflight.lock_path(out).write_text(f"{dead_pid()}\n")
    rep = reproduce(out=out, **QUICK)
    assert rep.files and not _preflight.lock_path(out).exists()


def test_non_empty_folder_needs_force_and_force_replaces_it_whole(tmp_path):
    out = tmp_path / "results"
    _, before = _first(out)
    (out / "mine.txt").write_text("old")
    with pytest.raises(OutputExistsError, match="not empty"):
        reproduce(out=out, **QUICK)
    one_line_error(["reproduce", "--out", str(out), "--T", "0.05", "--mode", "sampled", "--quiet"],
                   "not empty", "--force")
    reproduce(out=out, force=True, **QUICK)
    assert sorted(p.name for p in out.iterdir()) == sorted(before)  # replaced as a whole: mine.txt is gone
    assert listing(tmp_path) == sorted(["results", *(f"results/{n}" for n in before)])


def test_interrupted_force_leaves_the_old_folder_intact(tmp_path, monkeypatch):
    out = tmp_path / "results"
    _, before = _first(out)

    def killed(stage, target, replace):  # the process dies between staging and the rename
        assert stage.is_dir() and len(list(stage.iterdir())) == len(before)
        raise KeyboardInterrupt

    monkeypatch.setattr(_preflight, "_commit", killed)
    with pytest.raises(KeyboardInterrupt):
        reproduce(out=out, force=True, **QUICK)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert listing(tmp_path) == sorted(["results", *(f"results/{n}" for n in before)])  # no half folder


def test_kill_between_the_two_renames_is_repaired_by_the_next_run(tmp_path):
    out = tmp_path / "results"
    _, before = _first(out)
    pid = dead_pid()
    os.replace(out, tmp_path / f".hysfuzz-old-{pid}-results")  # the old folder moved aside, then the kill
    (tmp_path / f".hysfuzz-stage-{pid}-results").mkdir()
    (tmp_path / f".hysfuzz-stage-{pid}-results" / "table.md").write_text("half")
    with pytest.raises(OutputExistsError):  # the next run restores the old folder first, then refuses it
        reproduce(out=out, **QUICK)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert listing(tmp_path) == sorted(["results", *(f"results/{n}" for n in before)])


def test_full_disk_keeps_the_old_folder(tmp_path, monkeypatch):
    out = tmp_path / "results"
    _, before = _first(out)
    fail_replace(monkeypatch, errno.ENOSPC, when=lambda src, dst: str(dst).endswith("summary.json"))
    one_line_error(["reproduce", "--out", str(out), "--T", "0.05", "--mode", "sampled", "--quiet", "--force"],
                   "summary.json", os.strerror(errno.ENOSPC))
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize("case", ["under_file", "read_only", "docs_under_file", "huge"])
def test_refused_before_any_run(tmp_path, monkeypatch, case):
    (tmp_path / "f").write_text("x")
    args = ["reproduce", "--T", "0.05", "--mode", "sampled", "--quiet", "--out", str(tmp_path / "r")]
    if case == "under_file":
        args[-1] = str(tmp_path / "f" / "r")
        frag = "is a file"
    elif case == "read_only":
        deny_write(monkeypatch, tmp_path)
        frag = os.strerror(errno.EACCES)
    elif case == "docs_under_file":
        args += ["--docs", str(tmp_path / "f" / "docs")]
        frag = "--docs"
    else:
        args[2] = "1e9"
        frag = "T/dt"
    import hysfuzz.reproduction.runs as runs

    monkeypatch.setattr(runs, "_run_one", lambda *a, **k: pytest.fail("simulated before the check"))
    one_line_error(args, frag)
    assert listing(tmp_path) == ["f"]


def test_strict_json(tmp_path):
    r = invoke(["reproduce", "--out", str(tmp_path / "r"), "--T", "0.05", "--mode", "sampled", "--quiet", "--json"])
    assert r.exit_code == 0, r.output
    d = strict_json(r.stdout)
    strict_json((tmp_path / "r" / "summary.json").read_text())
    assert all(str(p).startswith(str(tmp_path / "r")) for p in d["files"].values())  # final names, not staging
