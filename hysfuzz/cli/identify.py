"""``hysfuzz identify``: the plant and hysteresis parameters of a scenario from a logged experiment."""

from __future__ import annotations

import os

import click

from .base import SCENARIO_METAVAR, echo_json, main


def _spec_for_file(spec: str) -> str:
    """``spec`` with an absolute file path, so that ``identified.py`` finds the scenario from anywhere."""
    from ..scenario_loader import _split, is_example

    if is_example(spec):
        return spec
    where, func = _split(spec)
    return f"{os.path.abspath(where)}:{func}" if os.path.isfile(where) else spec


@main.command()
@click.argument("log", metavar="LOG.csv", type=click.Path())
@click.option("--scenario", "scenario", required=True, metavar=SCENARIO_METAVAR,
              help="The model: example1..3 or your FILE.py:FUNCTION; the unknowns start from its values.")
@click.option("--param", "params", multiple=True, required=True, metavar="NAME",
              help="An unknown (repeat): a builder keyword (a, plant.a; the names hysfuzz sweep accepts), a "
                   "hysteresis parameter (alpha, B, c), x0[i] or omega0.")
@click.option("--out", type=click.Path(), default=None,
              help="Write report.json, fit.png, residuals.png, loop.png and identified.py into this folder.")
@click.option("--force", is_flag=True, help="Replace an existing non-empty --out folder as a whole.")
@click.option("--validation", type=float, default=0.3, show_default=True,
              help="Fraction of the log at its end held out for validation.")
@click.option("--json", "as_json", is_flag=True, help="Print report.json's content as one JSON object.")
def identify(log: str, scenario: str, params: tuple[str, ...], out: str | None, force: bool, validation: float,
             as_json: bool) -> None:
    """Estimate the named parameters of a scenario from LOG.csv (columns t,u,y and optionally x2, ...).

    Output-error fit by multiple shooting (CasADi) and IPOPT; prints the estimates with standard errors, the
    NRMSE on the estimation and validation segments and a residual whiteness test.

    Example: hysfuzz identify log.csv --scenario my_plant.py:build --param a1 --param alpha --param c
    --param B --out ident/
    """
    from .._preflight import check_folder
    from ..errors import OutputExistsError
    from ..identification import identify as _identify
    from ..identification import load_log
    from ..identification.output import write_identification

    if out is not None:  # before any work: the folder must be writable, and empty unless --force
        target = check_folder(out, name="--out")
        if target.is_dir() and any(target.iterdir()) and not force:
            raise OutputExistsError(f"{target} exists and is not empty; pass --force to replace it as a whole")
    data = load_log(log)
    spec = _spec_for_file(scenario)
    res = _identify(data, spec, list(params), validation=validation)
    files = write_identification(res, out, spec, force=force) if out is not None else {}
    if as_json:
        echo_json(res.report())
        return
    for line in res.lines():
        click.echo(line)
    for nm, path in files.items():
        click.echo(f"wrote {nm}: {path}")
