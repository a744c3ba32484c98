"""``hysfuzz sweep``: one parameter over a range, a table of runs (kept in a SQLite store, exported as CSV)."""

from __future__ import annotations

from typing import Any

import click
import numpy as np

from .._io import atomic_write
from .base import DT_HELP, QUIET_HELP, SCENARIO_METAVAR, T_HELP, main


@main.command()
@click.argument("example", metavar=SCENARIO_METAVAR)
@click.option("--param", "param", required=True,
              help="Swept parameter: plant.a, seed, x0[0], z0[3], u0, omega0, iafc.gamma1, iafc.k[0], abc.c, ... "
                   "(a name that cannot be applied is refused before any run, listing those that can); for your own "
                   "FILE.py:FUNCTION, plant.<name> or <name> is a keyword of the function.")
@click.option("--range", "range_", type=float, nargs=2, required=True, metavar="LOW HIGH",
              help="Range of the parameter: finite, LOW < HIGH (LOW = HIGH only with --runs 1).")
@click.option("--runs", type=int, default=11, show_default=True, help="Number of runs.")
@click.option("--random", "random_", is_flag=True, help="Uniform random draws in the range instead of a grid.")
@click.option("--draw-seed", "draw_seed", type=int, default=0, show_default=True,
              help="Seed of the random draws of --random (numpy.random.default_rng); not the scenario's seed, which "
                   "is swept as --param seed.")
@click.option("--controller", default="iafc", show_default=True, help="A controller of the example (iafc, abc).")
@click.option("--mode", type=click.Choice(["continuous", "sampled"]), default="continuous", show_default=True,
              help="CVODES on the closed-loop ODE, or a zero-order hold with sample time --dt (the compiled fast "
                   "path); the same default as `hysfuzz run`.")
@click.option("--T", "T", type=float, default=None, help=T_HELP)
@click.option("--dt", type=float, default=1e-3, show_default=True, help=DT_HELP)
@click.option("--out", "out", type=click.Path(), required=True,
              help="Export of the runs: CSV, or Parquet for a .parquet name (needs pyarrow); the store of record "
                   "is OUT's name with .sweep.sqlite beside it (an existing store of the same sweep is resumed).")
@click.option("--store", "store", type=click.Path(dir_okay=False), default=None,
              help="The SQLite store of the sweep [default: beside --out, a.csv -> a.sweep.sqlite].")
@click.option("--scheduler", "scheduler", default=None, metavar="ADDRESS",
              help="Run on a dask.distributed cluster: the scheduler's address (tcp://host:8786); this process "
                   "writes the store.")
@click.option("--plot", "plot", type=click.Path(), default=None, help="Save a plot of the metric.")
@click.option("--metric", type=click.Choice(["mse", "mse_after", "max_abs_e", "max_abs_u"]), default="mse",
              show_default=True, help="The metric summarised and plotted.")
@click.option("--force", is_flag=True, help="Start afresh: replace an existing store and --out (and --plot).")
@click.option("--quiet", is_flag=True, help=QUIET_HELP)
@click.option("--u-max", "u_max", type=float, default=None,
              help="Actuator saturation of every run (units of u); inf for none [default: the scenario's; the "
                   "examples': the paper's u_s = 10]. Recorded as the builder keyword u_max of every run.")
def sweep(example: str, param: str, range_: tuple[float, float], runs: int, random_: bool, draw_seed: int,
          controller: str, mode: str, T: float | None, dt: float, out: str, store: str | None,
          scheduler: str | None, plot: str | None, metric: str, force: bool, quiet: bool,
          u_max: float | None) -> None:
    """Sweep one parameter of a scenario over a range and tabulate the metric of each run.

    EXAMPLE is example1, example2, example3 or your own FILE.py:FUNCTION / package.module:FUNCTION.

    Example: hysfuzz sweep example1 --param plant.a --range 0.5 1.5 --runs 21 --mode sampled --out a.csv
    """
    from pathlib import Path

    from .. import sweeps as _sw
    from .._preflight import check_file, check_runs
    from .._validate import finite_scalar
    from ..errors import ParameterError
    from ..scenario_loader import load_builder
    from ..sweeps.distributions import check_run_count

    lo = finite_scalar("--range LOW", range_[0])
    hi = finite_scalar("--range HIGH", range_[1])
    check_runs(runs, "--runs")  # before the grid is made: --runs 99999999999 is refused, not a MemoryError
    check_run_count("--runs", runs)
    if runs > 1 and not lo < hi:
        raise ParameterError(f"--range needs LOW < HIGH for {runs} runs (got LOW={lo:g}, HIGH={hi:g}): "
                             "a degenerate grid")
    check_file(out, name="--out", force=True)  # an existing export of the same sweep is resumed
    if plot is not None:
        from ..plots import plot_formats

        check_file(plot, name="--plot", force=force, formats=plot_formats())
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
    kw["dt"] = dt
    if u_max is not None:  # a builder keyword of every run: part of the sweep's specification and of each row
        spec["u_max"] = u_max if random_ else [u_max]
    client = None
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            raise ParameterError("--scheduler needs dask.distributed (pip install 'dask[distributed]')") from None
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(f"--scheduler: cannot reach the Dask scheduler at {scheduler!r} ({exc})") from None
        kw["executor"] = client.get_executor()
    try:
        source = load_builder(example).sweep_source()
        res = _sw.sweep(source, spec, controller=controller, mode=mode, out=out, store=store, force=force,
                        progress=not quiet, **kw)
    finally:
        if client is not None:
            client.close()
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
