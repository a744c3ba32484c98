"""Adversarial tests of ``hysfuzz run``: bad targets, read-only and full disks, links, huge sizes, strict JSON.

Every refusal happens before the simulation (cheap: T = 0.2 s, sampled mode) and is one stderr line, exit 2.
"""

from __future__ import annotations

import errno
import os

import pytest
from adversarial_helpers import dead_pid, deny_write, fail_replace, listing, one_line_error, strict_json
from cli_helpers import invoke

RUN = ["run", "example1", "--mode", "sampled", "--T", "0.2"]


def test_out_under_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    one_line_error([*RUN, "--out", str(tmp_path / "f" / "sub")], "--out", "is a file")
    assert listing(tmp_path) == ["f"]


def test_out_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    one_line_error([*RUN, "--out", str(tmp_path / "f")], "is a file where a folder goes")
    assert (tmp_path / "f").read_text() == "x"


def test_dangling_symlink_and_loop(tmp_path):
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    one_line_error([*RUN, "--out", str(tmp_path / "dangling")], "dangling symlink")
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    one_line_error([*RUN, "--out", str(tmp_path / "a" / "x")], "symlink loop")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "dangling"]


def test_read_only_out(tmp_path, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    deny_write(monkeypatch, ro)
    one_line_error([*RUN, "--out", str(ro / "res")], "cannot write into", os.strerror(errno.EACCES))
    assert listing(ro) == []


def test_full_disk_while_writing(tmp_path, monkeypatch):
    fail_replace(monkeypatch, errno.ENOSPC)
    out = tmp_path / "res"
    one_line_error([*RUN, "--out", str(out)], os.strerror(errno.ENOSPC))
    assert not out.exists() and listing(tmp_path) == []  # no half folder, no staging folder, no lock


@pytest.mark.parametrize("args, frag", [
    (["--T", "1e9"], "1e+08 samples"),
    (["--T", "1e300"], "T/dt"),
    (["--dt", "1e-300"], "T/dt"),
])
def test_huge_sizes(args, frag):
    one_line_error(["run", "example1", "--mode", "sampled", *args], frag)


def test_strict_json_and_stale_temp_files(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    stale = out / f".hysfuzz-tmp-{dead_pid()}-example1_iafc_sampled.npz.abc.tmp"
    stale.write_bytes(b"half")
    mine = out / f".hysfuzz-tmp-{os.getpid()}-keep.tmp"  # a live writer's file stays
    mine.write_bytes(b"live")
    r = invoke([*RUN, "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    d = strict_json(r.stdout)
    assert d["status"] == "ok" and set(d["files"]) == {"tracking", "control", "error", "loop", "npz", "csv"}
    assert not stale.exists() and mine.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging folder or lock left
