"""Shared pieces of the adversarial CLI tests (tests/test_adversarial_<verb>.py).

* :func:`strict_json` parses JSON the way a strict parser does: a bare ``NaN``/``Infinity`` fails the test.
* :func:`dead_pid` is the pid of a process that has exited (for stale temp files and locks).
* :func:`deny_write` makes ``os.access(..., W_OK)`` false under a folder (the tests run as root, which may
  write anywhere, so the read-only case is simulated), :func:`fail_replace` makes ``os.replace`` raise an
  OSError such as ENOSPC (a full disk).
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from cli_helpers import invoke


def strict_json(text: str) -> Any:
    """``json.loads`` that refuses NaN, Infinity and -Infinity (RFC 8259)."""
    def bad(const: str) -> Any:
        raise AssertionError(f"non-standard JSON constant {const} in the output")
    return json.loads(text, parse_constant=bad)


def dead_pid() -> int:
    """The pid of a process that has exited."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def deny_write(monkeypatch: Any, folder: Path) -> None:
    """``os.access(p, W_OK)`` is False for ``folder`` and everything under it."""
    real = os.access
    folder = Path(folder).resolve()

    def access(path: Any, mode: int, *a: Any, **k: Any) -> bool:
        p = Path(path).resolve()
        if mode & os.W_OK and (p == folder or folder in p.parents):
            return False
        return real(path, mode, *a, **k)

    monkeypatch.setattr(os, "access", access)


def fail_replace(monkeypatch: Any, code: int = errno.ENOSPC, when: Any = None) -> None:
    """``os.replace(src, dst)`` raises OSError(code) (when ``when(src, dst)``, default always)."""
    real = os.replace

    def replace(src: Any, dst: Any, *a: Any, **k: Any) -> None:
        if when is None or when(src, dst):
            raise OSError(code, os.strerror(code), str(dst))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", replace)


def one_line_error(args: list[str], *fragments: str) -> str:
    """Exit 2, nothing on stdout, one stderr line ``hysfuzz <verb>...: error: ...`` with every fragment."""
    r = invoke(args)
    assert r.exit_code == 2, f"exit {r.exit_code}; stdout={r.stdout!r}; stderr={r.stderr!r}; exc={r.exception!r}"
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"hysfuzz {args[0]}") and ": error: " in lines[0], lines[0]
    for f in fragments:
        assert f in lines[0], f"{f!r} not in {lines[0]!r}"
    return lines[0]


def listing(folder: Path) -> list[str]:
    """Every name under ``folder`` (hidden ones too), relative, sorted."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))
