"""``hysfuzz sweep``: one parameter over a range, a table of runs."""

from __future__ import annotations

from typing import Any

import click
import numpy as np

from .._io import atomic_write
from .base import main


@main.command()
@click.argument("example")
@click.option("--param", "param", required=True, help="Swept parameter, e.g. plant.a, iafc.gamma1, x0[0], seed.")
@click.option("--range", "range_", type=float, nargs=2, required=True, metavar="LOW HIGH",
              help="Range of the parameter.")
@click.option("--runs", type=int, default=11, show_default=True, help="Number of runs.")
@click.option("--random", "random_", is_flag=True, help="Uniform random draws in the range instead of a grid.")
@click.option("--seed", "draw_seed", type=int, default=0, show_default=True, help="Seed of the random draws.")
@click.option("--mode", type=click.Choice(["sampled", "continuous"]), default="sampled", show_default=True)
@click.option("--T", "T", type=float, default=None, help="Horizon (s); default the example's.")
@click.option("--out", "out", type=click.Path(dir_okay=False), required=True,
              help="CSV of the runs (appended as they finish; an existing file of the same sweep is resumed).")
@click.option("--plot", "plot", type=click.Path(dir_okay=False), default=None, help="Save a plot of the metric.")
@click.option("--metric", type=click.Choice(["mse", "mse_after", "max_abs_e", "max_abs_u"]), default="mse",
              show_default=True)
@click.option("--force", is_flag=True, help="Overwrite an existing --out (and --plot) instead of resuming.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--u-max", "u_max", type=float, default=None,
              help="Actuator saturation of every run (units of u); inf for none [default: the example's, 10].")
def sweep(example: str, param: str, range_: tuple[float, float], runs: int, random_: bool, draw_seed: int,
          mode: str, T: float | None, out: str, plot: str | None, metric: str, force: bool, quiet: bool,
          u_max: float | None) -> None:
    """Sweep one parameter of an example over a range and tabulate the metric of each run.

    Example: hysfuzz sweep example1 --param plant.a --range 0.5 1.5 --runs 21 --out a.csv --plot a.png
    """
    from pathlib import Path

    from .. import sweeps as _sw
    from ..errors import OutputExistsError, ParameterError

    lo, hi = range_
    if runs < 1:
        raise ParameterError(f"--runs must be a positive integer (got {runs})")
    if plot is not None and Path(plot).exists() and not force:
        raise OutputExistsError(f"{plot} exists; pass --force to overwrite it")
    integer = param == "seed"
    if random_:
        values: Any = _sw.integers(int(lo), int(hi) + 1) if integer else _sw.uniform(lo, hi)
        spec = {param: values}
        kw: dict[str, Any] = {"runs": runs, "seed": draw_seed}
    else:
        grid = np.linspace(lo, hi, runs)
        spec = {param: sorted({int(round(v)) for v in grid}) if integer else grid.tolist()}
        kw = {}
    if T is not None:
        kw["T"] = T
    source: Any = example
    if u_max is not None:
        from .. import examples as _examples

        _examples.get(example, u_max=u_max)  # a bad example or bound: ParameterError before any run

        def source(params: dict[str, Any]) -> Any:
            return _examples.get(example, u_max=u_max, **params)
    res = _sw.sweep(source, spec, mode=mode, out=out, force=force, progress=not quiet, **kw)
    tab = res.table
    ok = tab[tab["status"] == "ok"]
    click.echo(f"{len(tab)} runs ({len(ok)} ok, {len(tab) - len(ok)} failed) in {res.wall_s:.2f} s -> {out}")
    if len(ok):
        best = ok.loc[ok[metric].idxmin()]
        click.echo(f"{metric}: min {ok[metric].min():.6g} at {param} = {best[param]:g}, "
                   f"max {ok[metric].max():.6g}, median {ok[metric].median():.6g}")
    for _, row in tab[tab["status"] != "ok"].head(5).iterrows():
        click.echo(f"run {row['run']} ({param} = {row[param]}) failed: {row['error']}")
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from ..sweeps.plots import plot_sweep

        fig = plot_sweep(res, param, metric)
        atomic_write(plot, lambda fh: fig.savefig(fh, format=Path(plot).suffix.lstrip(".") or "png"))
        click.echo(f"plot -> {plot}")
