"""Reproduce the paper's Section 4: the three examples with every controller, the MSE tables and the figures.

:func:`run_example` is one closed-loop run with its files (the ``hysfuzz run`` verb); :func:`reproduce` runs
every example with every controller in its ``scenario.controllers`` (``"iafc"``, and ``"abc"`` where it is
defined), compares the mean square errors (34) with the paper's Tables 1, 4 and 5 and writes the table, the
figures and a JSON summary (the ``hysfuzz reproduce`` verb); :func:`write_results_page` turns a report into the
Markdown results page ``docs/results.md``.
"""

from __future__ import annotations

from .runs import (
    NOT_GIVEN,
    UNITS,
    ReproductionReport,
    RunRecord,
    RunReport,
    reproduce,
    residual_error,
    run_example,
    sensitivity_runs,
    settling_time,
    write_results_page,
)

__all__ = [
    "RunRecord", "RunReport", "ReproductionReport", "run_example", "reproduce", "write_results_page",
    "sensitivity_runs", "settling_time", "residual_error",
    "NOT_GIVEN", "UNITS",
]
