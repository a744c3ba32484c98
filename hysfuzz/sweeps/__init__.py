"""Batched closed-loop runs (:func:`hysfuzz.sweep`): grids or random draws of parameters, on all local cores or any
Executor.

Modules: :mod:`~hysfuzz.sweeps.core` (:func:`sweep`, :class:`SweepResult`), :mod:`~hysfuzz.sweeps.params` (what a
parameter name does: the construction path, checked before any run), :mod:`~hysfuzz.sweeps.distributions`
(:func:`uniform`, :func:`loguniform`, :func:`normal`, :func:`integers`, :func:`choice`),
:mod:`~hysfuzz.sweeps.runner` (one run: the compiled fast path or :func:`hysfuzz.simulate`),
:mod:`~hysfuzz.sweeps.store` (the SQLite store of record: resume, concurrent writers),
:mod:`~hysfuzz.sweeps.workers` (process pools whose workers die with their parent) and
:mod:`~hysfuzz.sweeps.plots` (:func:`~hysfuzz.sweeps.plots.plot_sweep`).
"""

from __future__ import annotations

from .core import METRICS, SweepResult, sweep
from .distributions import Distribution, choice, integers, loguniform, normal, uniform

__all__ = ["sweep", "SweepResult", "Distribution", "uniform", "loguniform", "normal", "integers", "choice",
           "METRICS"]
