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
    assert {p[0] for p, _ in COMMANDS} == {"codegen", "design", "identify", "reproduce", "run", "study", "sweep"}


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
            if isinstance(p, click.Option) and p.opts[0] in ("--json", "--force", "--quiet", "--T", "--dt"):
                seen.setdefault(p.opts[0], set()).add((p.is_flag, p.default if p.opts[0] != "--T" else None))
    for opt, kinds in seen.items():
        assert len(kinds) == 1, f"{opt} differs between verbs: {kinds}"
    assert {"--json", "--force", "--T", "--dt"} <= set(seen)


#: what each seed option seeds, told by its help text: the scenario's seed (example 1's random theta(0)) is
#: ``--seed`` wherever it appears; the seed of a sweep's random draws is ``--draw-seed`` (#13); the seed of the
#: sensor noise (output feedback, #24) is ``--noise-seed``
SEEDS = {"--seed": "example 1's random theta(0)", "--draw-seed": "Seed of the random draws",
         "--noise-seed": "Seed of the sensor noise"}


def _seed_misuses(commands) -> list[str]:
    bad = []
    for path, cmd in commands:
        for p in cmd.params:
            opts = [o for o in (*p.opts, *getattr(p, "secondary_opts", [])) if o.startswith("--")]
            for o in opts:
                if "seed" not in o:
                    continue
                if o not in SEEDS:
                    bad.append(f"{' '.join(path)} {o}: a seed option must be one of {sorted(SEEDS)}")
                elif SEEDS[o] not in (p.help or ""):
                    bad.append(f"{' '.join(path)} {o} does not say it is {SEEDS[o]!r}: {p.help!r}")
    return bad


def test_seed_means_the_same_everywhere():
    assert not _seed_misuses(COMMANDS)
    where = {o: [" ".join(path) for path, cmd in COMMANDS for p in cmd.params if o in p.opts] for o in SEEDS}
    assert where == {"--seed": ["run"], "--draw-seed": ["sweep"], "--noise-seed": ["codegen", "run", "sweep"]}


def test_the_seed_check_can_fail():
    # the old spelling of sweep's draw seed, and a --seed whose help says something else, are both caught
    old = click.Command("sweep", params=[click.Option(["--seed", "draw_seed"], help="Seed of the random draws.")])
    other = click.Command("x", params=[click.Option(["--rng-seed"], help="Seed of the random draws.")])
    assert len(_seed_misuses([(("sweep",), old), (("x",), other)])) == 2


@pytest.mark.parametrize("verb, module", [(["reproduce"], "hysfuzz.reproduction.runs"),
                                          (["study", "hysteresis", "--no-compensation"], "hysfuzz.study.runs")])
def test_dt_reaches_every_simulation(verb, module, tmp_path, monkeypatch):
    # --dt of reproduce and study hysteresis is the dt of every run (the default would be 1e-3)
    import importlib

    mod = importlib.import_module(module)
    seen = []
    real = mod.simulate

    def spy(*args, **kwargs):
        seen.append(kwargs.get("dt"))
        return real(*args, **kwargs)

    monkeypatch.setattr(mod, "simulate", spy)
    r = invoke([*verb, "--out", str(tmp_path / "o"), "--mode", "sampled", "--T", "0.05", "--dt", "0.01", "--quiet",
                "--json"])
    assert r.exit_code == 0, r.output
    assert seen and set(seen) == {0.01}


def test_errors_in_the_cli_words(tmp_path):
    from adversarial_helpers import one_line_error

    args = ["run", "example1", "--mode", "sampled", "--T", "0.1", "--out", str(tmp_path)]
    assert invoke(args).exit_code == 0
    line = one_line_error(args, "--force")
    assert "force=True" not in line
    one_line_error(["run", "example1", "--T", "-1"], "--T must be positive")
