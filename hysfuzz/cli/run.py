"""``hysfuzz run``: one example (or the user's own scenario) with one controller, its MSE (34) beside the paper's."""

from __future__ import annotations

from typing import Any

import click

from .base import DT_HELP, SCENARIO_METAVAR, T_HELP, Summary, bound, main, num


def _lines(rep: Any) -> list[str]:
    """The plain-text summary of a :class:`~hysfuzz.reproduction.RunReport` (numbers by :mod:`hysfuzz._text`)."""
    rec = rep.record
    ratio = "" if rec.ratio is None else f"   ours/paper: {num(rec.ratio, '.3g')}"
    paper = f"paper ({rec.paper_table})" if rec.paper_table else "paper"
    return [
        f"{rec.example} / {rec.controller}, {rec.mode} mode, 0-{num(rec.T, 'g')} s, dt = {num(rec.dt, 'g')} s",
        f"MSE (0-{num(rec.T, 'g')} s):  {num(rec.mse, '.4e')}   {paper}: "
        f"{num(rec.paper_mse, '.4e', missing='not given')}{ratio}",
        f"MSE (1-{num(rec.T, 'g')} s):  {num(rec.mse_after_1s, '.4e', missing='-')}",
        f"max |u|:  {num(rec.max_abs_u)} (u_max = {bound(rec.u_max)})   reversals of u per 20 s: "
        f"{num(rec.reversals)}",
        f"wall time:  {num(rec.wall_s, '.3g')} s simulation, {num(rep.total_s, '.3g')} s in all",
        *(f"wrote {nm}: {path}" for nm, path in rep.files.items()),
    ]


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
def run(example: str, controller: str, mode: str, T: float | None, dt: float, seed: int | None,
        out: str | None, force: bool, u_max: float | None, as_json: bool) -> None:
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
    summary = Summary(as_json)

    def finish(r: Any) -> None:  # before --out's files are moved into place: a failure here writes nothing
        r.notes[:0] = notes
        summary.render(r.to_dict, lambda: _lines(r))

    rep = run_example(source, controller, mode=mode, T=T, dt=dt, seed=seed, out=out, force=force, u_max=u_max,
                      before_commit=finish)
    if not as_json:
        for note in rep.notes:
            click.echo(f"note: {note}", err=True)
    summary.echo()
