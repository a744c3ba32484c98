"""The output-feedback options (``docs/output-feedback.md``), defined once and applied by each verb with one line.

``@sensor_options`` adds ``--measure y --noise STD --quantum Q --delay N --observer KIND --observer-eps EPS
--levant-L L --noise-seed S``; the verb receives them as keyword arguments of the same names as the API's
(:meth:`hysfuzz.Scenario.output_feedback`, :func:`hysfuzz.reproduction.run_example`) and passes them on.
Applied to ``run`` and ``sweep`` (whose FIXED_BY_OPTION refuses an option with the ``--param`` it fixes) and to
``codegen`` (which refuses ``--measure`` and ``--observer``: the C export does not carry an observer yet).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

#: the estimators' CLI names (hysfuzz.estimation.OBSERVERS; spelled here so that --help does not import CasADi)
OBSERVER_NAMES = ("high-gain", "levant", "luenberger", "kalman")

_OPTIONS = (
    click.option("--measure", type=click.Choice(["y"]), default=None,
                 help="Output feedback: the controller gets an estimate from the measured output y (needs "
                      "--observer) instead of the whole state."),
    click.option("--noise", type=float, default=0.0, show_default=True,
                 help="Sensor noise: standard deviation of Gaussian noise on y (units of y)."),
    click.option("--quantum", type=float, default=0.0, show_default=True,
                 help="Sensor quantization step (units of y); 0 for none."),
    click.option("--delay", type=int, default=0, show_default=True, help="Sensor delay in whole samples."),
    click.option("--observer", type=click.Choice(OBSERVER_NAMES), default=None,
                 help="State estimator fed the measurements (docs/output-feedback.md)."),
    click.option("--observer-eps", "observer_eps", type=float, default=None,
                 help="eps (s) of the high-gain and luenberger observers: poles at -1/eps [default: 0.003]."),
    click.option("--levant-L", "levant_L", type=float, default=None,
                 help="Levant differentiator: bound L of |y^(n)| [default: 10 max |y_m^(n)|]."),
    click.option("--noise-seed", "noise_seed", type=int, default=0, show_default=True,
                 help="Seed of the sensor noise."),
)


def sensor_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Add the output-feedback options to a click command (module docstring)."""
    for opt in reversed(_OPTIONS):
        f = opt(f)
    return f
