"""``hysfuzz study``: studies beyond the paper (other hysteresis models)."""

from __future__ import annotations

import json

import click

from .base import SCENARIO_METAVAR, HysfuzzGroup, load_scenario_arg, main, write_json


@main.group(cls=HysfuzzGroup)
def study() -> None:
    """Studies beyond the paper."""


@study.command("hysteresis")
@click.option("--out", "out", type=click.Path(file_okay=False), default="study-hysteresis", show_default=True,
              help="Directory for hysteresis_study_<mode>.png, hysteresis_models.png, hysteresis_study.json.")
@click.option("--mode", type=click.Choice(["continuous", "sampled", "both"]), default="both", show_default=True,
              help="Simulation mode(s).")
@click.option("--horizon", "T", type=float, default=None, help="Horizon T (s); default the example's (20 s).")
@click.option("--scenario", "scenario", default="example1", show_default=True, metavar=SCENARIO_METAVAR,
              help="The scenario whose controllers are tried (its hysteresis must be backlash-like).")
@click.option("--no-compensation", is_flag=True, help="Skip the PI-inverse feed-forward run (iafc_ff).")
@click.option("--json", "as_json", is_flag=True, help="Print the table as one JSON object.")
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
def study_hysteresis(out: str, mode: str, T: float | None, scenario: str, no_compensation: bool, as_json: bool,
                     force: bool) -> None:
    """A scenario's controllers (default example 1's), designed for the backlash-like model, against other
    hysteresis models.

    Prints a table of MSEs (and how far each model is from Assumption 2) and writes the figures.
    """
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    from .. import study as _study
    from ..errors import OutputExistsError
    from ..simulation import MODES
    from ..study import plots as _plots

    modes = MODES if mode == "both" else (mode,)
    paths = {k: Path(out) / f"hysteresis_{k}" for k in ("models.png", "study.json")}
    paths.update({md: Path(out) / f"hysteresis_study_{md}.png" for md in modes})
    for p in paths.values():
        if p.exists() and not force:
            raise OutputExistsError(f"{p} exists; pass --force to overwrite it")
    echo = (lambda msg: click.echo(msg, err=True)) if not as_json else None
    sc = load_scenario_arg(scenario)
    res = _study.hysteresis_study(sc, modes=modes, T=T, compensate=not no_compensation, progress=echo)
    for md in modes:
        _plots.save_figure(_plots.study_figure(res, mode=md), paths[md], force=force)
    _plots.save_figure(_plots.loops_figure(res.models, res.models.get("backlash_like")), paths["models.png"],
                       force=force)
    write_json(paths["study.json"], res.to_dict(), force)
    if as_json:
        click.echo(json.dumps(res.to_dict()))
    else:
        click.echo(res.table())
        click.echo(f"figures and table written to {out}/")


