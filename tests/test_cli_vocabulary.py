"""One CLI vocabulary (#17): every option of every verb has help text, and shared options are spelled alike.

Walks click's command tree (``hysfuzz``, its verbs and the ``study`` group's verbs) and checks each option's
``--help`` entry; the shared spellings are :data:`SHARED` (the horizon is ``--T`` everywhere, the sample time
``--dt``, no ``--progress/--no-progress`` next to ``--quiet``, ...).
"""

from __future__ import annotations

import click
import pytest
from cli_helpers import invoke

from hysfuzz.cli import main

#: the one spelling of each shared thing, and spellings that must not appear beside it
SHARED = {"--T": ["--horizon", "--t"], "--dt": ["--sample-time", "--ts"], "--mode": [], "--out": ["--output"],
          "--force": ["--overwrite"], "--json": [], "--quiet": ["--progress", "--no-progress", "--silent"]}


def _commands(group: click.Group = main, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], click.Command]]:
    out = []
    for name, cmd in sorted(group.commands.items()):
        if isinstance(cmd, click.Group):
            out.extend(_commands(cmd, (*path, name)))
        else:
            out.append(((*path, name), cmd))
    return out


COMMANDS = _commands()


def test_the_tree_has_every_verb():
    assert {p[0] for p, _ in COMMANDS} == {"codegen", "design", "reproduce", "run", "study", "sweep"}


@pytest.mark.parametrize("path, cmd", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_every_option_has_help_and_shared_spellings(path, cmd):
    r = invoke([*path, "--help"])
    assert r.exit_code == 0, r.output
    for p in cmd.params:
        if isinstance(p, click.Option):
            assert p.help and p.help.strip(), f"{' '.join(path)} {p.opts[0]} has no help text"
            assert p.opts[0] in r.stdout
            for opt in (*p.opts, *p.secondary_opts):
                for good, bad in SHARED.items():
                    assert opt not in bad, f"{' '.join(path)} spells {good} as {opt}"
    opts = {o for p in cmd.params for o in (*p.opts, *getattr(p, "secondary_opts", []))}
    for good in ("--T", "--dt"):  # the same thing under a name that differs only in case is not allowed
        assert not ({good.lower(), good.upper()} - {good}) & opts


def test_shared_options_mean_the_same_everywhere():
    seen: dict[str, set[tuple]] = {}
    for _path, cmd in COMMANDS:
        for p in cmd.params:
            if isinstance(p, click.Option) and p.opts[0] in ("--json", "--force", "--quiet", "--T"):
                seen.setdefault(p.opts[0], set()).add((p.is_flag, p.default if p.opts[0] != "--T" else None))
    for opt, kinds in seen.items():
        assert len(kinds) == 1, f"{opt} differs between verbs: {kinds}"
    assert {"--json", "--force", "--T"} <= set(seen)


def test_errors_in_the_cli_words(tmp_path):
    from adversarial_helpers import one_line_error

    args = ["run", "example1", "--mode", "sampled", "--T", "0.1", "--out", str(tmp_path)]
    assert invoke(args).exit_code == 0
    line = one_line_error(args, "--force")
    assert "force=True" not in line
    one_line_error(["run", "example1", "--T", "-1"], "--T must be positive")
