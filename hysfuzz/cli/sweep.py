"""``hysfuzz sweep``: one parameter over a range, a table of runs (kept in a SQLite store, exported as CSV)."""

from __future__ import annotations

import numbers
from typing import Any

import click

from .._io import atomic_write
from .._text import num
from ..errors import ParameterError
from ._sensor_options import sensor_options
from .base import DT_HELP, QUIET_HELP, SCENARIO_METAVAR, T_HELP, main

#: the options of this verb that fix, for every run, a value a swept parameter would set: the parameter's name
#: (a builder keyword, also written ``plant.<name>``) -> the option. ``u_max`` is a builder keyword of every run;
#: ``T`` and ``dt`` are the horizon and step ``simulate`` is given, over whatever the scenario says (a builder
#: of your own may take ``T``). ``--param NAME`` with its option given is refused before any run (one table:
#: tests/test_cli_sweep.py checks every pair, and that every option named like a sweepable name is here).
FIXED_BY_OPTION = {"u_max": "--u-max", "T": "--T", "dt": "--dt",
                   # the output-feedback options (cli/_sensor_options.py) fix an argument of the sensor or observer
                   "sensor.noise_std": "--noise", "sensor.quantum": "--quantum", "sensor.delay": "--delay",
                   "sensor.seed": "--noise-seed", "observer.eps": "--observer-eps", "observer.L": "--levant-L"}
#: the time the metric mse_after starts (s): the library's default ``after``
_AFTER = 1.0


def _check_not_fixed(ctx: click.Context, param: str) -> None:
    """Refuse ``--param NAME`` when the option that fixes NAME (:data:`FIXED_BY_OPTION`) was given too."""
    name = param.removeprefix("plant.")
    opt = FIXED_BY_OPTION.get(name)
    if opt is None:
        return
    dest = next(p.name for p in ctx.command.params if opt in getattr(p, "opts", ()))
    if ctx.get_parameter_source(dest) not in (None, click.core.ParameterSource.DEFAULT):
        raise ParameterError(f"--param {param} and {opt} both set {name}: --param sweeps it over --range, {opt} "
                             f"fixes it for every run; give one of them")


def _integer_grid(param: str, lo: float, hi: float, runs: int, random_: bool) -> Any:
    """The values of an integer parameter (docs/sweep.md, "Integer parameters"): integer bounds; a grid of
    distinct integers (--runs at most HIGH - LOW + 1); random draws with repeats (exactly --runs runs)."""
    import numpy as np

    from .. import sweeps as _sw

    if lo != int(lo) or hi != int(hi):
        raise ParameterError(f"--param {param} takes integers: --range LOW HIGH must be integers "
                             f"(got {lo:g}, {hi:g})")
    lo_i, hi_i = int(lo), int(hi)
    if random_:
        return _sw.integers(lo_i, hi_i + 1)
    count = hi_i - lo_i + 1
    if runs > count:
        raise ParameterError(f"--runs {runs} is more than the {count} integers of --range {lo_i} {hi_i} for the "
                             f"integer parameter {param}: a grid runs each value once; give --runs {count} or "
                             f"fewer, or --random for {runs} draws (repeats allowed)")
    values = [int(np.floor(v + 0.5)) for v in np.linspace(lo_i, hi_i, runs)]
    assert len(set(values)) == runs, values  # a step of at least 1 rounds to distinct integers
    return values


@main.command()
@click.pass_context
@click.argument("example", metavar=SCENARIO_METAVAR)
@click.option("--param", "param", required=True,
              help="Swept parameter: plant.a, seed, x0[0], z0[3], u0, omega0, iafc.gamma1, iafc.k[0], abc.c, ...; "
                   "with --measure y --observer KIND also sensor.noise_std, sensor.quantum, sensor.delay, "
                   "sensor.seed, observer.eps, observer.L, ... "
                   "(a name that cannot be applied is refused before any run, listing those that can); for your own "
                   "FILE.py:FUNCTION, plant.<name> or <name> is a keyword of the function.")
@click.option("--range", "range_", type=float, nargs=2, required=True, metavar="LOW HIGH",
              help="Range of the parameter: finite, LOW < HIGH (LOW = HIGH only with --runs 1); integers for an "
                   "integer parameter (seed), whose grid has at most HIGH - LOW + 1 runs.")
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
                   "is OUT's name with .sweep.sqlite beside it (an existing store of the same sweep is resumed). "
                   "Not the store itself, nor a .sqlite name.")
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
@sensor_options
def sweep(ctx: click.Context, example: str, param: str, range_: tuple[float, float], runs: int, random_: bool,
          draw_seed: int, controller: str, mode: str, T: float | None, dt: float, out: str, store: str | None,
          scheduler: str | None, plot: str | None, metric: str, force: bool, quiet: bool,
          u_max: float | None, **feedback: Any) -> None:
    """Sweep one parameter of a scenario over a range and tabulate the metric of each run.

    EXAMPLE is example1, example2, example3 or your own FILE.py:FUNCTION / package.module:FUNCTION.

    Example: hysfuzz sweep example1 --param plant.a --range 0.5 1.5 --runs 21 --mode sampled --out a.csv
    """
    from pathlib import Path

    import numpy as np

    from .. import sweeps as _sw
    from .._preflight import check_file, check_runs
    from .._validate import finite_scalar
    from ..scenario_loader import load_builder
    from ..sweeps import params as _params
    from ..sweeps.distributions import check_run_count
    from ..sweeps.store import check_export, same_path, store_path

    _check_not_fixed(ctx, param)
    lo = finite_scalar("--range LOW", range_[0])
    hi = finite_scalar("--range HIGH", range_[1])
    check_runs(runs, "--runs")  # before the grid is made: --runs 99999999999 is refused, not a MemoryError
    check_run_count("--runs", runs)
    if runs > 1 and not lo < hi:
        raise ParameterError(f"--range needs LOW < HIGH for {runs} runs (got LOW={lo:g}, HIGH={hi:g}): "
                             "a degenerate grid")
    check_file(out, name="--out", force=True)  # an existing export of the same sweep is resumed
    spath = store_path(out, store)
    check_export(out, spath, name="--out", store_name="--store")
    if plot is not None:
        from ..plots import plot_formats

        check_file(plot, name="--plot", force=force, formats=plot_formats())
        for opt, other in (("--out", out), ("--store", spath)):
            if same_path(plot, other):
                raise ParameterError(f"--plot {plot} and {opt} {other} are the same file; give --plot another name")
        if metric == "mse_after" and T is not None and T < _AFTER:
            raise ParameterError(f"--metric mse_after is the MSE over t >= {_AFTER:g} s: with --T {T:g} every run's "
                                 "value is NaN and there is nothing to plot; give --T >= 1 or another --metric")
    builder = load_builder(example)
    source = builder.sweep_source()
    scenario = builder
    wrapped = _with_feedback(source, feedback, dt)
    if wrapped is not source:  # every run measures y: sensor.* and observer.* are names of its runs
        source = wrapped
        scenario = lambda: wrapped.apply(builder())  # noqa: E731
    if _params.integer_valued(param, controller, builder.fn, scenario):
        values: Any = _integer_grid(param, lo, hi, runs, random_)
    else:
        values = _sw.uniform(lo, hi) if random_ else np.linspace(lo, hi, runs).tolist()
    spec: dict[str, Any] = {param: values}
    kw: dict[str, Any] = {"runs": runs, "seed": draw_seed} if random_ else {}
    if T is not None:
        kw["T"] = T
    kw["dt"] = dt
    if u_max is not None:  # a builder keyword of every run: part of the sweep's specification and of each row
        spec["u_max"] = u_max if random_ else [u_max]
    client = None
    if scheduler is not None:
        from ..sweeps.workers import dask_client

        client = dask_client(scheduler, name="--scheduler")
        kw["executor"] = client.get_executor()
    try:
        res = _sw.sweep(source, spec, controller=controller, mode=mode, out=out, store=store, force=force,
                        progress=not quiet, **kw)
    finally:
        if client is not None:
            client.close()
    lines, finite = _lines(res.table, res.wall_s, param, metric, out)
    for line in lines:
        click.echo(line)
    if plot is not None:
        if not len(finite):
            raise ParameterError(f"--plot {plot}: no run has a finite {metric}, nothing to plot (no plot written; "
                                 f"the runs are in {out})")
        import matplotlib

        matplotlib.use("Agg")
        from ..sweeps.plots import plot_sweep

        fig = plot_sweep(res, param, metric)
        atomic_write(plot, lambda fh: fig.savefig(fh, format=Path(plot).suffix.lstrip(".") or "png"))
        click.echo(f"plot -> {plot}")


def _with_feedback(source: Any, feedback: dict[str, Any], dt: float) -> Any:
    """``source`` whose every run measures y (``--measure y --observer KIND ...``), or ``source`` itself without
    ``--measure``; the refusals of ``hysfuzz run`` (an output-feedback option without ``--measure y``, ``--measure``
    without ``--observer``), before any run. A Kalman gain is designed for the sweep's ``--dt`` (as ``run`` does);
    a run at another dt is refused by the observer."""
    from ..reproduction.runs import feedback_options
    from ..sweeps.params import OutputFeedback

    opts = feedback_options(**feedback)
    if opts is not None and opts["observer"] == "kalman":
        opts["sample_time"] = dt
    return source if opts is None else OutputFeedback(source, tuple(sorted(opts.items())))


def _lines(tab: Any, wall_s: float, param: str, metric: str, out: str) -> tuple[list[str], Any]:
    """The plain-text summary of a sweep (numbers by :mod:`hysfuzz._text`) and the ok runs with a finite metric."""
    import numpy as np

    ok = tab[tab["status"] == "ok"]
    lines = [f"{len(tab)} runs ({len(ok)} ok, {len(tab) - len(ok)} failed) in {num(wall_s, '.2f')} s -> {out}"]
    finite = ok[np.isfinite(ok[metric].to_numpy(dtype=float))]
    if len(finite):
        best = finite.loc[finite[metric].idxmin()]
        lines.append(f"{metric}: min {num(finite[metric].min(), '.6g')} at {param} = {_number(best[param])}, "
                     f"max {num(finite[metric].max(), '.6g')}, median {num(finite[metric].median(), '.6g')}"
                     + (f" ({len(ok) - len(finite)} ok run(s) without a finite value)" if len(finite) < len(ok)
                        else ""))
    elif len(ok):
        lines.append(f"{metric}: no run has a finite value" + (f" (the MSE over t >= {num(_AFTER, 'g')} s of runs "
                                                               "shorter than that)" if metric == "mse_after" else ""))
    for _, row in tab[tab["status"] != "ok"].head(5).iterrows():
        lines.append(f"run {row['run']} ({param} = {_number(row[param])}) failed: {row['error']}")
    return lines, finite


def _number(v: Any) -> str:
    """A parameter value of the summary: a real number by :func:`hysfuzz._text.num` with ``g`` (``inf`` for an
    unbounded u_max), anything else (a choice such as ``tanh``) as it is."""
    if isinstance(v, numbers.Real) and not isinstance(v, bool):
        return num(v, "g")
    return str(v)
