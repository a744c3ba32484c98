"""``hysfuzz study``: studies beyond the paper (other hysteresis models)."""

from __future__ import annotations

import click

from .base import (
    DT_HELP,
    QUIET_HELP,
    SCENARIO_METAVAR,
    T_HELP,
    HysfuzzGroup,
    Summary,
    load_scenario_arg,
    main,
    write_json,
)


@main.group(cls=HysfuzzGroup)
def study() -> None:
    """Studies beyond the paper."""


@study.command("hysteresis")
@click.option("--out", "out", type=click.Path(), default="study-hysteresis", show_default=True,
              help="Directory for hysteresis_study_<mode>.png, hysteresis_models.png, hysteresis_study.json.")
@click.option("--mode", type=click.Choice(["continuous", "sampled", "both"]), default="both", show_default=True,
              help="Simulation mode(s).")
@click.option("--T", "T", type=float, default=None, help=T_HELP)
@click.option("--dt", type=float, default=1e-3, show_default=True, help=DT_HELP)
@click.option("--scenario", "scenario", default="example1", show_default=True, metavar=SCENARIO_METAVAR,
              help="The scenario whose controllers are tried (its hysteresis must be backlash-like).")
@click.option("--no-compensation", is_flag=True, help="Skip the PI-inverse feed-forward run (iafc_ff).")
@click.option("--json", "as_json", is_flag=True, help="Print the table as one JSON object.")
@click.option("--force", is_flag=True, help="Replace an existing, non-empty --out folder as a whole.")
@click.option("--quiet", is_flag=True, help=QUIET_HELP)
def study_hysteresis(out: str, mode: str, T: float | None, dt: float, scenario: str, no_compensation: bool,
                     as_json: bool, force: bool, quiet: bool) -> None:
    """A scenario's controllers (default example 1's), designed for the backlash-like model, against other
    hysteresis models.

    Prints a table of MSEs (and how far each model is from Assumption 2) and writes the figures.
    """
    import matplotlib

    matplotlib.use("Agg")
    from .. import study as _study
    from .._preflight import staged_folder
    from ..simulation import MODES
    from ..study import plots as _plots

    modes = MODES if mode == "both" else (mode,)
    echo = (lambda msg: click.echo(msg, err=True)) if not (as_json or quiet) else None
    summary = Summary(as_json)
    sc = load_scenario_arg(scenario)  # before the folder is locked: a broken file is one line, nothing written
    # complete folder or none: checked and locked before the first run, renamed into place when complete
    with staged_folder(out, name="--out", force=force, replace=True) as st:
        paths = {k: st.folder / f"hysteresis_{k}" for k in ("models.png", "study.json")}
        paths.update({md: st.folder / f"hysteresis_study_{md}.png" for md in modes})
        res = _study.hysteresis_study(sc, modes=modes, T=T, dt=dt, compensate=not no_compensation, progress=echo)
        for md in modes:
            _plots.save_figure(_plots.study_figure(res, mode=md), paths[md])
        _plots.save_figure(_plots.loops_figure(res.models, res.models.get("backlash_like")), paths["models.png"])
        write_json(paths["study.json"], res.to_dict(), True)
        # rendered before the folder is moved into place: a summary that fails leaves no folder
        summary.render(res.to_dict, lambda: [res.table(), f"figures and table written to {out}/"])
    summary.echo()
