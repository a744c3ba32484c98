"""Figures of a sweep: a metric over a swept parameter (matplotlib, object-oriented API, no pyplot state)."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..errors import ParameterError

__all__ = ["plot_sweep"]


def plot_sweep(result: Any, parameter: str | None = None, metric: str = "mse", *, logy: bool = True) -> Figure:
    """The metric of each run over one swept parameter; failed runs marked on the axis.

    Parameters
    ----------
    result : SweepResult or pandas.DataFrame
        What :func:`hysfuzz.sweeps.sweep` returned (or its ``table``).
    parameter : str, optional
        The column on the x axis (default: the first swept parameter).
    metric : str
        ``mse``, ``mse_after``, ``max_abs_e`` or ``max_abs_u``.
    logy : bool
        Logarithmic y axis.

    Returns
    -------
    matplotlib.figure.Figure
    """
    table = getattr(result, "table", result)
    params = getattr(result, "parameters", None) or [c for c in table.columns if c not in (
        "run", "status", "error", "mse", "mse_after", "max_abs_e", "max_abs_u", "wall_s")]
    parameter = parameter or params[0]
    for nm, col in (("parameter", parameter), ("metric", metric)):
        if col not in table.columns:
            raise ParameterError(f"{nm} must be a column of the sweep table (got {col!r}; columns {list(table)})")
    ok = table["status"] == "ok"
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.add_subplot()
    x = np.asarray(table[parameter], dtype=float)
    y = np.asarray(table[metric], dtype=float)
    order = np.argsort(x[ok.to_numpy()], kind="stable")
    ax.plot(x[ok.to_numpy()][order], y[ok.to_numpy()][order], "o-", ms=3, lw=1, label=metric)
    if (~ok).any():
        ax.plot(x[~ok.to_numpy()], np.full((~ok).sum(), np.nanmin(y) if np.isfinite(y).any() else 1.0), "rx",
                label="failed")
    if logy and np.all(y[ok.to_numpy()] > 0):
        ax.set_yscale("log")
    ax.set_xlabel(parameter)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} over {parameter} ({int(ok.sum())} ok, {int((~ok).sum())} failed)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig
