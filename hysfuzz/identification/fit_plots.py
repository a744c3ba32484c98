"""Figures of an identification (:func:`~hysfuzz.identification.identify`): the fit, the residuals and the identified
hysteresis loop, as matplotlib figures returned to the caller (``hysfuzz identify --out`` saves them)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .core import IdentificationResult

__all__ = ["plot_fit", "plot_residuals", "plot_identified_loop"]


def plot_fit(res: IdentificationResult) -> Figure:
    """Measured y and the output simulated from t0 with the estimates; the validation segment shaded."""
    fig = Figure(figsize=(8, 3.5), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(res.t, res.y, lw=0.8, label="measured y")
    ax.plot(res.t, res.y_sim, lw=0.8, ls="--", label="simulated y (estimates)")
    if res.n_estimation < res.t.size:
        ax.axvspan(res.t[res.n_estimation], res.t[-1], color="0.9", label="validation")
    val = "n/a" if res.nrmse_validation is None else f"{res.nrmse_validation:.3g}"
    ax.set(xlabel="t (s)", ylabel="y", title=f"NRMSE {res.nrmse:.3g} (estimation), {val} (validation)")
    ax.legend(fontsize=8)
    return fig


def plot_residuals(res: IdentificationResult) -> Figure:
    """The output error y - y_sim and its autocorrelation (estimation segment) with the band 1.96/sqrt(n)."""
    fig = Figure(figsize=(8, 5), layout="constrained")
    a1, a2 = fig.subplots(2, 1)
    r = res.y - res.y_sim
    a1.plot(res.t, r, lw=0.6)
    a1.set(xlabel="t (s)", ylabel="y - y_sim", title="output error")
    e = r[: res.n_estimation] - r[: res.n_estimation].mean()
    m = res.whiteness["lags"]
    rho = [float(e[:-k] @ e[k:] / (e @ e)) for k in range(1, m + 1)]
    band = 1.96 / np.sqrt(e.size)
    a2.bar(np.arange(1, m + 1), rho, width=0.6)
    a2.axhline(band, color="r", ls="--", lw=0.8)
    a2.axhline(-band, color="r", ls="--", lw=0.8)
    verdict = "white" if res.whiteness["white"] else "NOT white"
    a2.set(xlabel="lag (samples)", ylabel="autocorrelation",
           title=f"residual {verdict} (Ljung-Box p = {res.whiteness['p_value']:.3g})")
    return fig


def plot_identified_loop(res: IdentificationResult) -> Figure:
    """The identified hysteresis output w against u along the log (the loop the estimates draw)."""
    fig = Figure(figsize=(4.5, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(res.u, res.w_sim, lw=0.8)
    hy = res.scenario.plant.hysteresis
    ax.set(xlabel="u", ylabel="w", title=f"identified {type(hy).__name__}")
    return fig
