"""Reproduce the paper's Section 4: the three examples with every controller, the MSE tables and the figures.

:func:`run_example` is one closed-loop run with its files (the ``hysfuzz run`` verb); :func:`reproduce` runs
every example with every controller in its ``scenario.controllers`` (``"iafc"``, and ``"abc"`` where it is
defined), compares the mean square errors (34) with the paper's Tables 1, 4 and 5 and writes the table, the
figures and a JSON summary (the ``hysfuzz reproduce`` verb); :func:`write_results_page` turns a report into the
Markdown results page ``docs/results.md``.

Modules: :mod:`~hysfuzz.reproduction.records` (the records, the table, CSV and JSON),
:mod:`~hysfuzz.reproduction.runs` (the runs and their files), :mod:`~hysfuzz.reproduction.page` (the results
page and its discussion), :mod:`~hysfuzz.reproduction.sensitivity` (the runs behind the discussion),
:mod:`~hysfuzz.reproduction.metrics` (settling time and residual error),
:mod:`~hysfuzz.reproduction.ranking` (the unpublished choices varied one at a time, the ABC's c_2),
:mod:`~hysfuzz.reproduction.detector` (the direction detector's boundary layer against the reversals of u) and
:mod:`~hysfuzz.reproduction.drift` (the disturbed set-ups of the parameter-drift study).
"""

from __future__ import annotations

from .metrics import residual_error, settling_time
from .page import write_results_page
from .ranking import c2_runs, ranking_conclusion, ranking_markdown, ranking_runs
from .records import NOT_GIVEN, ReproductionReport, RunRecord, RunReport
from .runs import UNITS, reproduce, run_example
from .sensitivity import sensitivity_runs

__all__ = [
    "RunRecord", "RunReport", "ReproductionReport", "run_example", "reproduce", "write_results_page",
    "sensitivity_runs", "settling_time", "residual_error",
    "ranking_runs", "ranking_markdown", "ranking_conclusion", "c2_runs",
    "NOT_GIVEN", "UNITS",
]
