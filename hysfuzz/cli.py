"""Command-line interface: ``hysfuzz <verb> ...`` (also ``python -m hysfuzz``).

The CLI is thin: every verb parses its options, calls the library and prints the result.

Conventions shared by every verb
--------------------------------
* Any :class:`~hysfuzz.errors.HysfuzzError` raised by a verb is printed as ONE line on stderr,
  ``hysfuzz <verb>: error: <message>``, and the exit status is 2 (no traceback). This is done once,
  in :class:`HysfuzzGroup`; click's own usage errors keep click's format and exit status 2.
* Options that take a list of numbers (``--k 10 1``) are declared with ``cls=NumberListOption``:
  the option consumes every following token that reads as a number, up to the next token that
  does not (an option such as ``--q``, or ``--``). ``--k 10 --k 1`` and ``--k 10,1`` mean the
  same. Negative numbers are fine (``--k -1 1``). A verb with such an option cannot also take a
  numeric positional argument right after it.

Adding a verb::

    @main.command()
    @click.option(...)
    def run(...):
        ...
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from importlib import metadata
from typing import Any

import click
import numpy as np

from ._io import atomic_write
from .errors import HysfuzzError

__all__ = ["main", "HysfuzzGroup", "HysfuzzCommand", "NumberListOption"]


def _version() -> str:
    try:
        return metadata.version("hysfuzz")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0.1.0+unknown"


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _is_complex(token: str) -> bool:
    try:
        complex(token.replace(" ", ""))
    except ValueError:
        return False
    return True


class NumberListOption(click.Option):
    """An option taking one or more numbers: ``--k 10 1``, ``--k 10 --k 1`` or ``--k 10,1``.

    Declared with ``multiple=True``; :class:`HysfuzzCommand` rewrites ``--k 10 1`` into
    ``--k 10 --k 1`` before click parses the arguments, and the values are split on commas here.
    The callback returns a tuple of floats (or of complex numbers with ``complex_values=True``),
    empty if the option was not given.
    """

    def __init__(self, *args: Any, complex_values: bool = False, **kwargs: Any) -> None:
        kwargs["multiple"] = True
        kwargs.setdefault("type", str)
        kwargs.setdefault("metavar", "X [X ...]")
        super().__init__(*args, **kwargs)
        self.complex_values = complex_values

    def is_number(self, token: str) -> bool:
        """True if ``token`` (possibly a comma list) reads as numbers for this option."""
        check = _is_complex if self.complex_values else _is_float
        parts = [p for p in token.split(",") if p.strip()]
        return bool(parts) and all(check(p.strip()) for p in parts)

    def type_cast_value(self, ctx: click.Context, value: Any) -> tuple:
        raw = super().type_cast_value(ctx, value) or ()
        out: list[Any] = []
        conv: Callable[[str], Any] = (
            (lambda s: complex(s.replace(" ", ""))) if self.complex_values else float
        )
        for item in raw:
            for part in str(item).split(","):
                part = part.strip()
                if not part:
                    continue
                try:
                    out.append(conv(part))
                except ValueError:
                    raise click.BadParameter(
                        f"{part!r} is not a number", ctx=ctx, param=self
                    ) from None
        return tuple(out)


class HysfuzzCommand(click.Command):
    """A click command that lets :class:`NumberListOption` options consume several tokens."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        greedy: dict[str, NumberListOption] = {}
        for p in self.get_params(ctx):
            if isinstance(p, NumberListOption):
                for name in p.opts:
                    greedy[name] = p
        out: list[str] = []
        i = 0
        while i < len(args):
            tok = args[i]
            if tok == "--":
                out.extend(args[i:])
                break
            name, eq, first = tok.partition("=")
            opt = greedy.get(name)
            if opt is None:
                out.append(tok)
                i += 1
                continue
            out.append(tok)
            i += 1
            if not eq:
                if i < len(args):  # the first value is taken whatever it looks like
                    out.append(args[i])
                    i += 1
            while i < len(args) and opt.is_number(args[i]):
                out.extend([name, args[i]])
                i += 1
        return super().parse_args(ctx, out)


class HysfuzzGroup(click.Group):
    """The ``hysfuzz`` group: turns a :class:`HysfuzzError` of any verb into one line and status 2.

    Its verbs are :class:`HysfuzzCommand` by default.
    """

    command_class = HysfuzzCommand

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except HysfuzzError as exc:
            where = ctx.command_path
            if ctx.invoked_subcommand:
                where = f"{where} {ctx.invoked_subcommand}"
            msg = " ".join(str(exc).split())  # one line, whatever the message
            click.echo(f"{where}: error: {msg}", err=True)
            ctx.exit(2)


@click.group(
    name="hysfuzz", cls=HysfuzzGroup, context_settings={"help_option_names": ["-h", "--help"]}
)
@click.version_option(_version(), "--version", prog_name="hysfuzz")
def main() -> None:
    """Adaptive fuzzy control (IAFC) of nonlinear systems with backlash-like hysteresis."""


# ---------------------------------------------------------------------------------- design
def _matrix(a: Any) -> str:
    return np.array2string(np.asarray(a, dtype=float), precision=6, suppress_small=True,
                           separator=", ", prefix="  ")


def _pole_str(z: complex) -> str:
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.6g}j"


def _print_design(d: Any) -> None:
    from .design import format_polynomial

    yes = {True: "yes", False: "no"}
    click.echo(f"k = [{', '.join(f'{v:g}' for v in d.k)}]")
    click.echo(f"error polynomial (15): {format_polynomial(d.error_polynomial)}")
    click.echo(f"error poles: {', '.join(_pole_str(z) for z in d.poles)}")
    click.echo(f"k Hurwitz: {yes[bool(d.hurwitz)]}")
    click.echo(f"Lambda (22) =\n  {_matrix(d.Lambda)}")
    click.echo(f"Q =\n  {_matrix(d.Q)}")
    if d.P is None:
        click.echo("P (28): none (k is not Hurwitz)")
    else:
        click.echo(f"P (28), Lambda^T P + P Lambda = -Q =\n  {_matrix(d.P)}")
    click.echo(f"P positive definite: {yes[bool(d.P_positive_definite)]}")


@main.command()
@click.option("--k", "k", cls=NumberListOption, metavar="K1 [K2 ...]",
              help="Gains k1..kn of s^n + k1 s^(n-1) + ... + kn (paper: --k 10 1).")
@click.option("--poles", "poles", cls=NumberListOption, complex_values=True, metavar="P1 [P2 ...]",
              help="Choose k from these error poles instead (complex as -1+2j, conjugate pairs).")
@click.option("--q", "q", type=float, default=50.0, show_default=True,
              help="Q = q I in Lambda^T P + P Lambda = -Q (28).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def design(k: Sequence[float], poles: Sequence[complex], q: float, as_json: bool) -> None:
    """Design Lambda (22) and P (28) for gains k (or error poles), with Q = q I.

    Example: hysfuzz design --k 10 1 --q 50  (gives the paper's P = [[255, 25], [25, 5]]).
    """
    from . import design as _design

    if bool(k) == bool(poles):
        raise click.UsageError("give exactly one of --k and --poles")
    gains = _design.gains_from_poles(poles) if poles else k
    d = _design.design(gains, q, strict=True)
    if as_json:
        click.echo(json.dumps(d.to_dict()))
    else:
        _print_design(d)


# ---------------------------------------------------------------------------------- codegen
@main.command()
@click.argument("example")
@click.option("--controller", "controller", default="iafc", show_default=True,
              help="Controller of the example to export (iafc, abc).")
@click.option("--sample-time", "sample_time", type=float, default=1e-3, show_default=True,
              help="Sample time Ts (s) the step function is generated for.")
@click.option("--out", "out", type=click.Path(file_okay=False), required=True, help="Output directory.")
@click.option("--name", "name", default=None, help="C prefix of the API and files (default: the controller name).")
@click.option("--force", is_flag=True, help="Write into an output directory that has files in it.")
@click.option("--verify", "do_verify", is_flag=True,
              help="Compile the code and compare it with the CasADi Functions and the sampled simulation.")
@click.option("--precision", type=click.Choice(["double", "float"]), default="double", show_default=True,
              help="C type to compile with for --verify (-Dcasadi_real=float).")
@click.option("--points", type=int, default=1000, show_default=True, help="Random points for --verify.")
@click.option("--horizon", type=float, default=None,
              help="Closed-loop horizon (s) of --verify (default: the example's T).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def codegen(example: str, controller: str, sample_time: float, out: str, name: str | None, force: bool,
            do_verify: bool, precision: str, points: int, horizon: float | None, as_json: bool) -> None:
    """Export a controller of EXAMPLE as C code (CasADi code generator plus a plain C wrapper).

    Example: hysfuzz codegen example1 --controller iafc --out gen/ --verify
    """
    from . import codegen as _codegen
    from . import examples as _examples
    from ._validate import positive

    positive("sample-time", sample_time)
    if horizon is not None:
        positive("horizon", horizon)
    if points < 1:
        raise click.BadParameter(f"must be a positive integer (got {points})", param_hint="--points")
    sc = _examples.get(example)
    ctrl = sc.controller(controller)
    res = _codegen.export(ctrl, out, sample_time, name, scenario=sc, force=force)
    rep = _codegen.verify(ctrl, res, scenario=sc, n_points=points, T=horizon,
                           precision=precision) if do_verify else None
    if as_json:
        click.echo(json.dumps({"out": str(res.out_dir), "files": res.files, "sizes": res.sizes,
                               "verify": rep.to_dict() if rep else None}))
    else:
        click.echo(f"wrote {len(res.files)} files to {res.out_dir}: {', '.join(res.files)}")
        st = res.sizes["step"]
        b = res.sizes["bytes_double_32bit"]
        click.echo(f"step work arrays: sz_w={st['sz_w']} reals, sz_iw={st['sz_iw']}, sz_arg={st['sz_arg']}, "
                   f"sz_res={st['sz_res']}; memory {b['static']} B static + {b['state']} B state (double)")
        click.echo(f"build: cd {res.out_dir} && make")
        if rep is not None:
            for line in rep.lines():
                click.echo(line)
    if rep is not None and not rep.ok:
        raise SystemExit(1)


# ---------------------------------------------------------------------------------- run
def _e(v: Any) -> str:
    return "not given" if v is None else f"{v:.4e}"


@main.command()
@click.argument("example")
@click.option("--controller", default="iafc", show_default=True, help="A controller of the example (iafc, abc).")
@click.option("--mode", type=click.Choice(["continuous", "sampled"]), default="continuous", show_default=True,
              help="CVODES on the closed-loop ODE, or a zero-order hold with sample time --dt.")
@click.option("--T", "T", type=float, default=None, help="Horizon (s) [default: the example's, 20].")
@click.option("--dt", type=float, default=1e-3, show_default=True,
              help="Sample time (sampled mode) or output grid step (continuous mode), s.")
@click.option("--seed", type=int, default=None,
              help="Seed of example 1's random theta(0) [default: 0]; examples 2 and 3 ignore it (with a note).")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Write the figures (PNG) and the time series (NPZ, CSV) into this folder.")
@click.option("--force", is_flag=True, help="Overwrite existing files in --out.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def run(example: str, controller: str, mode: str, T: float | None, dt: float, seed: int | None,
        out: str | None, force: bool, as_json: bool) -> None:
    """Simulate one example with one controller and print its MSE (34) beside the paper's.

    Example: hysfuzz run example1 --mode sampled --out results/
    """
    from .reproduction import run_example

    rep = run_example(example, controller, mode=mode, T=T, dt=dt, seed=seed, out=out, force=force)
    rec = rep.record
    if as_json:
        click.echo(json.dumps(rep.to_dict()))
        return
    for note in rep.notes:
        click.echo(f"note: {note}", err=True)
    ratio = "" if rec.ratio is None else f"   ours/paper: {rec.ratio:.3g}"
    click.echo(f"{rec.example} / {rec.controller}, {rec.mode} mode, 0-{rec.T:g} s, dt = {rec.dt:g} s")
    paper = f"paper ({rec.paper_table})" if rec.paper_table else "paper"
    click.echo(f"MSE (0-{rec.T:g} s):  {_e(rec.mse)}   {paper}: {_e(rec.paper_mse)}{ratio}")
    click.echo(f"MSE (1-{rec.T:g} s):  {'-' if rec.mse_after_1s is None else _e(rec.mse_after_1s)}")
    click.echo(f"wall time:  {rec.wall_s:.3g} s simulation, {rep.total_s:.3g} s in all")
    for nm, path in rep.files.items():
        click.echo(f"wrote {nm}: {path}")


# ---------------------------------------------------------------------------------- reproduce
@main.command()
@click.option("--out", type=click.Path(file_okay=False), default="results", show_default=True,
              help="Folder for the table (Markdown, CSV), the figures (PNG) and summary.json.")
@click.option("--mode", type=click.Choice(["continuous", "sampled"]), default="continuous", show_default=True,
              help="Simulation mode of every run.")
@click.option("--T", "T", type=float, default=None, help="Horizon (s) [default: the paper's 20].")
@click.option("--force", is_flag=True, help="Overwrite existing files.")
@click.option("--docs", type=click.Path(file_okay=False), default=None,
              help="Also (re)generate DOCS/results.md and DOCS/img/results/ from this run.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON summary instead of the table.")
def reproduce(out: str, mode: str, T: float | None, force: bool, docs: str | None, progress: bool,
              as_json: bool) -> None:
    """Run the paper's three examples with every controller; print and write the MSE table and the figures.

    Example: hysfuzz reproduce --out results/
    """
    from . import reproduction as _rep

    report = _rep.reproduce(mode=mode, out=out, force=force, progress=progress, T=T)
    page = None
    if docs is not None:
        cmd = f"hysfuzz reproduce --docs {docs}" + (f" --mode {mode}" if mode != "continuous" else "")
        page = _rep.write_results_page(report, docs, command=cmd, force=force)
    if as_json:
        d = report.to_dict()
        if page is not None:
            d["files"]["results_page"] = str(page)
        click.echo(json.dumps(d))
        return
    click.echo(report.markdown(), nl=False)
    for ex, w in report.winners().items():
        failed = [r.controller for r in report.records if r.example == ex and r.status != "ok"]
        ours = w["ours"] or ("- (" + ", ".join(failed) + " failed)" if failed else "- (one controller)")
        click.echo(f"{ex}: lower MSE ours: {ours}; paper: {w['paper'] or 'not given'}")
    for r in report.records:
        if r.status != "ok":
            click.echo(f"{r.example} {r.controller} failed: {r.message}", err=True)
    click.echo(f"wrote {len(report.files)} files into {out} in {report.wall_s:.1f} s")
    if page is not None:
        click.echo(f"wrote {page}")


# ---------------------------------------------------------------------------------- study
@main.group(cls=HysfuzzGroup)
def study() -> None:
    """Studies beyond the paper."""


@study.command("hysteresis")
@click.option("--out", "out", type=click.Path(file_okay=False), default="study-hysteresis", show_default=True,
              help="Directory for hysteresis_study_<mode>.png, hysteresis_models.png, hysteresis_study.json.")
@click.option("--mode", type=click.Choice(["continuous", "sampled", "both"]), default="both", show_default=True,
              help="Simulation mode(s).")
@click.option("--horizon", "T", type=float, default=None, help="Horizon T (s); default the example's (20 s).")
@click.option("--no-compensation", is_flag=True, help="Skip the PI-inverse feed-forward run (iafc_ff).")
@click.option("--json", "as_json", is_flag=True, help="Print the table as one JSON object.")
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
def study_hysteresis(out: str, mode: str, T: float | None, no_compensation: bool, as_json: bool,
                     force: bool) -> None:
    """Example 1's controllers, designed for the backlash-like model, against other hysteresis models.

    Prints a table of MSEs (and how far each model is from Assumption 2) and writes the figures.
    """
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    from . import study as _study
    from .errors import OutputExistsError
    from .simulation import MODES
    from .study import plots as _plots

    modes = MODES if mode == "both" else (mode,)
    paths = {k: Path(out) / f"hysteresis_{k}" for k in ("models.png", "study.json")}
    paths.update({md: Path(out) / f"hysteresis_study_{md}.png" for md in modes})
    for p in paths.values():
        if p.exists() and not force:
            raise OutputExistsError(f"{p} exists; pass --force to overwrite it")
    echo = (lambda msg: click.echo(msg, err=True)) if not as_json else None
    res = _study.hysteresis_study(modes=modes, T=T, compensate=not no_compensation, progress=echo)
    for md in modes:
        _plots.save_figure(_plots.study_figure(res, mode=md), paths[md], force=force)
    _plots.save_figure(_plots.loops_figure(res.models, res.models.get("backlash_like")), paths["models.png"],
                       force=force)
    _write_json(paths["study.json"], res.to_dict(), force)
    if as_json:
        click.echo(json.dumps(res.to_dict()))
    else:
        click.echo(res.table())
        click.echo(f"figures and table written to {out}/")


def _write_json(path: Any, obj: Any, force: bool) -> None:
    atomic_write(path, lambda fh: json.dump(obj, fh, indent=1, default=float), binary=False, force=force)


# ---------------------------------------------------------------------------------- sweep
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
def sweep(example: str, param: str, range_: tuple[float, float], runs: int, random_: bool, draw_seed: int,
          mode: str, T: float | None, out: str, plot: str | None, metric: str, force: bool, quiet: bool) -> None:
    """Sweep one parameter of an example over a range and tabulate the metric of each run.

    Example: hysfuzz sweep example1 --param plant.a --range 0.5 1.5 --runs 21 --out a.csv --plot a.png
    """
    from pathlib import Path

    from . import sweeps as _sw
    from .errors import OutputExistsError, ParameterError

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
    res = _sw.sweep(example, spec, mode=mode, out=out, force=force, progress=not quiet, **kw)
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
        from .sweeps.plots import plot_sweep

        fig = plot_sweep(res, param, metric)
        atomic_write(plot, lambda fh: fig.savefig(fh, format=Path(plot).suffix.lstrip(".") or "png"))
        click.echo(f"plot -> {plot}")
