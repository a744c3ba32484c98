"""``hysfuzz reproduce``: the paper's three examples with every controller."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from .base import DT_HELP, QUIET_HELP, T_HELP, Summary, main, num


@main.command()
@click.option("--out", type=click.Path(), default="results", show_default=True,
              help="Folder for the table (Markdown, CSV), the figures (PNG) and summary.json.")
@click.option("--mode", type=click.Choice(["continuous", "sampled"]), default="continuous", show_default=True,
              help="Simulation mode of every run.")
@click.option("--T", "T", type=float, default=None, help=T_HELP)
@click.option("--dt", type=float, default=1e-3, show_default=True, help=DT_HELP)
@click.option("--force", is_flag=True, help="Replace an existing, non-empty --out folder as a whole.")
@click.option("--docs", type=click.Path(), default=None,
              help="Also (re)generate DOCS/results.md and DOCS/img/results/ from this run.")
@click.option("--quiet", is_flag=True, help=QUIET_HELP)
@click.option("--u-max", "u_max", type=float, default=None,
              help="Actuator saturation of the bounded table (units of u) [default: the paper's u_s = 10]; the "
                   "unbounded table (inf) is printed beside it.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON summary instead of the table.")
def reproduce(out: str, mode: str, T: float | None, dt: float, force: bool, docs: str | None, quiet: bool,
              u_max: float | None, as_json: bool) -> None:
    """Run the paper's three examples with every controller; print and write the MSE table and the figures.

    Example: hysfuzz reproduce --out results/
    """
    from .. import reproduction as _rep
    from .._preflight import check_file, check_folder

    if docs is not None:  # the docs targets too are checked before the first simulation
        check_folder(docs, name="--docs")
        check_file(Path(docs) / "results.md", name="--docs", force=force)
        check_folder(Path(docs) / "img" / "results", name="--docs")
    summary = Summary(as_json)
    page: Path | None = None

    def render(r: Any) -> None:  # before --out is moved into place (and again with the --docs page)
        summary.render(lambda: _dict(r, page), lambda: _lines(r, out, page))

    report = _rep.reproduce(mode=mode, out=out, force=force, progress=not quiet, T=T, dt=dt, u_max=u_max,
                            before_commit=render)
    if docs is not None:  # from the figures of the committed --out folder (the page copies them)
        cmd = f"hysfuzz reproduce --docs {docs}" + (f" --mode {mode}" if mode != "continuous" else "")
        page = _rep.write_results_page(report, docs, command=cmd, force=force)
        render(report)
    if not as_json:
        for r in report.records:
            if r.status != "ok":
                click.echo(f"{r.example} {r.controller} failed: {r.message}", err=True)
    summary.echo()


def _dict(report: Any, page: Any) -> dict[str, Any]:
    d = report.to_dict()
    if page is not None:
        d["files"]["results_page"] = str(page)
    return d


def _lines(report: Any, out: str, page: Any) -> list[str]:
    """The plain-text summary of a :class:`~hysfuzz.reproduction.ReproductionReport`: the table(s) and winners."""
    lines = report.markdown().splitlines()
    if report.unbounded is not None:
        lines += ["", "Without the input bound (u_max = inf):", "", *report.unbounded.markdown().splitlines()]
    for ex, w in report.winners().items():
        failed = [r.controller for r in report.records if r.example == ex and r.status != "ok"]
        ours = w["ours"] or ("- (" + ", ".join(failed) + " failed)" if failed else "- (one controller)")
        lines.append(f"{ex}: lower MSE ours: {ours}; paper: {w['paper'] or 'not given'}")
    lines.append(f"wrote {len(report.files)} files into {out} in {num(report.wall_s, '.1f')} s")
    if page is not None:
        lines.append(f"wrote {page}")
    return lines
