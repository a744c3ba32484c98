"""``hysfuzz design``: Lambda (22), the error poles and P (28) for gains k."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import click

from .base import SCENARIO_METAVAR, NumberListOption, echo_json, load_scenario_arg, main


def _matrix(a: Any) -> str:
    import numpy as np  # here: `hysfuzz --help` needs no numpy

    return np.array2string(np.asarray(a, dtype=float), precision=6, suppress_small=True,
                           separator=", ", prefix="  ")


def _pole_str(z: complex) -> str:
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.6g}j"


def _print_design(d: Any) -> None:
    from ..design import format_polynomial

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
@click.option("--scenario", "scenario", default=None, metavar=SCENARIO_METAVAR,
              help="Instead of --k/--poles: check the IAFC design of a scenario (your own FILE.py:FUNCTION).")
@click.option("--controller", "controller", default="iafc", show_default=True,
              help="With --scenario: the IAFC of the scenario to check.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def design(k: Sequence[float], poles: Sequence[complex], q: float, scenario: str | None, controller: str,
           as_json: bool) -> None:
    """Design Lambda (22) and P (28) for gains k (or error poles), with Q = q I; or check a scenario's IAFC.

    With --scenario: Lambda, P, the error poles, P b and the adaptation speeds of the scenario's IAFC, and the
    checks of Assumption 1 (g > 0 on the g-basis span), c > B, c and d against the hysteresis, the reference
    inside the bases' spans and g-hat(0) against g (the last two advisory: "warn"). Exit status 1 when a
    check (not a warning) fails.

    Example: hysfuzz design --k 10 1 --q 50  (gives the paper's P = [[255, 25], [25, 5]]);
    hysfuzz design --scenario my_plant.py:build
    """
    from .. import design as _design

    if scenario is not None:
        if k or poles:
            raise click.UsageError("give either --scenario or --k/--poles, not both")
        from ..design_report import design_report

        rep = design_report(load_scenario_arg(scenario), controller)
        if as_json:
            echo_json(rep.to_dict())
        else:
            for line in rep.lines():
                click.echo(line)
        if not rep.ok:
            raise SystemExit(1)
        return
    if bool(k) == bool(poles):
        raise click.UsageError("give exactly one of --k and --poles")
    gains = _design.gains_from_poles(poles) if poles else k
    d = _design.design(gains, q, strict=True)
    if as_json:
        echo_json(d.to_dict())
    else:
        _print_design(d)
