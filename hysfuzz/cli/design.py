"""``hysfuzz design``: Lambda (22), the error poles and P (28) for gains k."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import click
import numpy as np

from .base import SCENARIO_METAVAR, NumberListOption, Summary, complex_num, load_scenario_arg, main, num


def _matrix(a: Any) -> str:
    return np.array2string(np.asarray(a, dtype=float), precision=6, suppress_small=True,
                           separator=", ", prefix="  ")


def _lines(d: Any) -> list[str]:
    """The plain-text summary of a :class:`~hysfuzz.design.Design` (numbers by :mod:`hysfuzz._text`)."""
    from ..design import format_polynomial

    yes = {True: "yes", False: "no"}
    out = [f"k = [{', '.join(num(v, 'g') for v in d.k)}]",
           f"error polynomial (15): {format_polynomial(d.error_polynomial)}",
           f"error poles: {', '.join(complex_num(z) for z in d.poles)}",
           f"k Hurwitz: {yes[bool(d.hurwitz)]}",
           f"Lambda (22) =\n  {_matrix(d.Lambda)}",
           f"Q =\n  {_matrix(d.Q)}",
           "P (28): none (k is not Hurwitz)" if d.P is None else
           f"P (28), Lambda^T P + P Lambda = -Q =\n  {_matrix(d.P)}",
           f"P positive definite: {yes[bool(d.P_positive_definite)]}"]
    return out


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

    summary = Summary(as_json)
    if scenario is not None:
        if k or poles:
            raise click.UsageError("give either --scenario or --k/--poles, not both")
        from ..design_report import design_report

        rep = design_report(load_scenario_arg(scenario), controller)
        summary.render(rep.to_dict, rep.lines)
        summary.echo()
        if not rep.ok:
            raise SystemExit(1)
        return
    if bool(k) == bool(poles):
        raise click.UsageError("give exactly one of --k and --poles")
    gains = _design.gains_from_poles(poles) if poles else k
    d = _design.design(gains, q, strict=True)
    summary.render(d.to_dict, lambda: _lines(d))
    summary.echo()
