"""Adversarial tests of the targets of ``hysfuzz codegen`` (its export checks are tests/test_codegen.py's):
the output folder is checked before anything is generated."""

from __future__ import annotations

import errno
import os

import pytest
from adversarial_helpers import deny_write, listing, one_line_error

import hysfuzz.codegen as codegen


@pytest.mark.parametrize("case", ["under_file", "is_file", "dangling", "read_only"])
def test_out_checked_before_export(tmp_path, monkeypatch, case):
    monkeypatch.setattr(codegen, "export", lambda *a, **k: pytest.fail("exported before the check"))
    (tmp_path / "f").write_text("x")
    out = tmp_path / "gen"
    frag = {"under_file": "is a file", "is_file": "is a file where a folder goes", "dangling": "dangling symlink",
            "read_only": os.strerror(errno.EACCES)}[case]
    if case == "under_file":
        out = tmp_path / "f" / "gen"
    elif case == "is_file":
        out = tmp_path / "f"
    elif case == "dangling":
        out.symlink_to(tmp_path / "nowhere")
    else:
        deny_write(monkeypatch, tmp_path)
    before = listing(tmp_path)
    one_line_error(["codegen", "example1", "--out", str(out)], "--out", frag)
    assert listing(tmp_path) == before
