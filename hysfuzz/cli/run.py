"""``hysfuzz run``: one example (or the user's own scenario) with one controller, its MSE (34) beside the paper's."""

from __future__ import annotations

from typing import Any

import click

from ._sensor_options import sensor_options
from .base import DT_HELP, SCENARIO_METAVAR, T_HELP, echo_json, main


def _e(v: Any) -> str:
    return "not given" if v is None else f"{v:.4e}"


@main.command()
@click.argument("example", metavar=SCENARIO_METAVAR)
@click.option("--controller", default="iafc", show_default=True, help="A controller of the scenario (iafc, abc).")
@click.option("--mode", type=click.Choice(["continuous", "sampled"]), default="continuous", show_default=True,
              help="CVODES on the closed-loop ODE, or a zero-order hold with sample time --dt.")
@click.option("--T", "T", type=float, default=None, help=T_HELP)
@click.option("--dt", type=float, default=1e-3, show_default=True, help=DT_HELP)
@click.option("--seed", type=int, default=None,
              help="Seed of example 1's random theta(0) [default: 0]; examples 2 and 3 ignore it (with a note); "
                   "passed to your own build(seed=...) if it takes one.")
@click.option("--out", type=click.Path(), default=None,
              help="Write the figures (PNG) and the time series (NPZ, CSV) into this folder.")
@click.option("--force", is_flag=True, help="Overwrite this run's existing files in --out (other files stay).")
@click.option("--u-max", "u_max", type=float, default=None,
              help="Actuator saturation |u| <= U_MAX (units of u); inf for none [default: the scenario's; the "
                   "examples': the paper's u_s = 10].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@sensor_options
def run(example: str, controller: str, mode: str, T: float | None, dt: float, seed: int | None,
        out: str | None, force: bool, u_max: float | None, as_json: bool, **feedback: Any) -> None:
    """Simulate one scenario with one controller and print its MSE (34) beside the paper's.

    EXAMPLE is example1, example2, example3 or your own FILE.py:FUNCTION / package.module:FUNCTION
    returning a hysfuzz.Scenario. --json also carries the metrics (IAE, ISE, ITAE, settling time, ...).

    Example: hysfuzz run example1 --mode sampled --out results/; hysfuzz run my_plant.py:build --json
    """
    from ..reproduction import run_example
    from ..scenario_loader import is_example, load_builder

    notes: list[str] = []
    source: Any = example
    if not is_example(example):
        builder = load_builder(example)
        kw: dict[str, Any] = {}
        if seed is not None:
            if builder.accepts("seed"):
                kw["seed"] = seed
            else:
                notes.append(f"{example} takes no seed: seed={seed} ignored")
        source, seed = builder(**kw), None
    rep = run_example(source, controller, mode=mode, T=T, dt=dt, seed=seed, out=out, force=force, u_max=u_max,
                      **feedback)
    rep.notes[:0] = notes
    rec = rep.record
    if as_json:
        echo_json(rep.to_dict())
        return
    for note in rep.notes:
        click.echo(f"note: {note}", err=True)
    ratio = "" if rec.ratio is None else f"   ours/paper: {rec.ratio:.3g}"
    click.echo(f"{rec.example} / {rec.controller}, {rec.mode} mode, 0-{rec.T:g} s, dt = {rec.dt:g} s")
    paper = f"paper ({rec.paper_table})" if rec.paper_table else "paper"
    click.echo(f"MSE (0-{rec.T:g} s):  {_e(rec.mse)}   {paper}: {_e(rec.paper_mse)}{ratio}")
    click.echo(f"MSE (1-{rec.T:g} s):  {'-' if rec.mse_after_1s is None else _e(rec.mse_after_1s)}")
    click.echo(f"max |u|:  {rec.max_abs_u:.4g} (u_max = {rec.u_max:g})   reversals of u per 20 s: "
               f"{rec.reversals:.4g}")
    click.echo(f"wall time:  {rec.wall_s:.3g} s simulation, {rep.total_s:.3g} s in all")
    if rep.result.estimation_rms is not None:
        click.echo(f"RMS estimation error: {', '.join(f'{v:.4g}' for v in rep.result.estimation_rms)}")
    for nm, path in rep.files.items():
        click.echo(f"wrote {nm}: {path}")
