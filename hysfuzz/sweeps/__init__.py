"""Batched closed-loop runs (:func:`hysfuzz.sweep`): grids or random draws of parameters, on all local cores or any
Executor.

Modules: :mod:`~hysfuzz.sweeps.core` (:func:`sweep`, :class:`SweepResult`; how parameter names map onto a run),
:mod:`~hysfuzz.sweeps.distributions` (:func:`uniform`, :func:`loguniform`, :func:`normal`, :func:`integers`,
:func:`choice`), :mod:`~hysfuzz.sweeps.runner` (one run: the compiled fast path or :func:`hysfuzz.simulate`),
:mod:`~hysfuzz.sweeps.csvfile` (the ``out`` file and resume) and :mod:`~hysfuzz.sweeps.plots`
(:func:`~hysfuzz.sweeps.plots.plot_sweep`).
"""

from __future__ import annotations

from .core import METRICS, SweepResult, sweep
from .distributions import Distribution, choice, integers, loguniform, normal, uniform

__all__ = ["sweep", "SweepResult", "Distribution", "uniform", "loguniform", "normal", "integers", "choice",
           "METRICS"]
