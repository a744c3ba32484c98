"""Shared helpers for CLI tests: assert the "one line on stderr, exit status 2" convention of ``hysfuzz``.

Usage from any test module (pytest puts ``tests/`` on ``sys.path``)::

    from cli_helpers import assert_cli_error
    assert_cli_error(["run", "--T", "-1"], "T must be positive", "T=-1")
"""

from __future__ import annotations

from collections.abc import Sequence

from click.testing import CliRunner, Result

from hysfuzz.cli import main


def invoke(args: Sequence[str]) -> Result:
    """Run ``hysfuzz <args>`` in-process; stdout and stderr are kept apart."""
    return CliRunner().invoke(main, list(args))


def assert_cli_error(args: Sequence[str], *fragments: str) -> str:
    """Assert that ``hysfuzz <args>`` fails the way a HysfuzzError must: exit status 2, nothing on stdout,
    exactly one line on stderr of the form ``hysfuzz <verb>: error: <message>`` containing every fragment,
    no traceback and no exception escaping. Returns that line."""
    r = invoke(args)
    assert r.exit_code == 2, f"exit {r.exit_code}; stdout={r.stdout!r}; stderr={r.stderr!r}; exc={r.exception!r}"
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert r.stdout == "", r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    line = lines[0]
    assert "Traceback" not in r.stderr
    # "hysfuzz <verb>: error: ..." (a group's subcommand adds its name: "hysfuzz study hysteresis: error: ...")
    assert line.startswith(f"hysfuzz {args[0]}") and ": error: " in line, line
    for f in fragments:
        assert f in line, f"{f!r} not in {line!r}"
    return line
