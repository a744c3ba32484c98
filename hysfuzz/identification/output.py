"""What ``hysfuzz identify --out DIR`` writes, and the figures of an identification.

``DIR/report.json`` (:meth:`IdentificationResult.report`), ``DIR/fit.png`` (measured and simulated y, the
validation segment shaded), ``DIR/residuals.png`` (the output error and its autocorrelation with the 95 % band),
``DIR/loop.png`` (the identified hysteresis loop w(u) along the log) and ``DIR/identified.py``, whose ``build()``
returns the scenario with the estimates (:func:`hysfuzz.identification.identified_scenario`). The folder is
built in a staging folder and moved into place complete (:func:`hysfuzz._preflight.staged_folder`); nothing is
written when the identification fails.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .._io import atomic_write, dumps
from .._preflight import staged_folder
from ..study.plots import save_figure
from .core import IdentificationResult

__all__ = ["plot_fit", "plot_residuals", "plot_identified_loop", "write_identification", "FILES"]

#: the files of an identification folder
FILES = ("report.json", "fit.png", "residuals.png", "loop.png", "identified.py")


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


def _identified_py(res: IdentificationResult, spec: str) -> str:
    val = "n/a" if res.nrmse_validation is None else f"{res.nrmse_validation:.4g}"
    est = ",\n".join(f"    {n!r}: {v!r}" for n, v in res.estimates.items())
    return f'''"""The scenario identified by ``hysfuzz identify`` from {spec}: build() returns it with the estimates.

Run it with every verb: ``hysfuzz run identified.py:build``, ``hysfuzz design --scenario identified.py:build``.
The fit: NRMSE {res.nrmse:.4g} (estimation), {val} (validation); see report.json.
"""

from hysfuzz.identification import identified_scenario

#: the scenario the estimates apply to
SOURCE = {spec!r}
#: the estimates (report.json has their standard errors)
ESTIMATES = {{
{est},
}}


def build():
    """The scenario of SOURCE with ESTIMATES (hysfuzz.identification.identified_scenario)."""
    return identified_scenario(SOURCE, ESTIMATES)
'''


def write_identification(res: IdentificationResult, out: str | os.PathLike, spec: str, *,
                         force: bool = False) -> dict[str, Path]:
    """Write the identification folder ``out`` (module docstring), staged and moved into place complete.

    ``spec`` is the scenario as ``identified.py`` should load it again (an example name, or ``FILE.py:FUNCTION``
    with an absolute path).
    """
    text = _identified_py(res, spec)
    report = dumps(res.report(), indent=1) + "\n"
    figures: dict[str, Any] = {"fit.png": plot_fit, "residuals.png": plot_residuals, "loop.png": plot_identified_loop}
    with staged_folder(out, name="--out", force=force, replace=True) as st:
        target = st.target
        atomic_write(st.path(target / "report.json"), lambda fh: fh.write(report), binary=False)
        atomic_write(st.path(target / "identified.py"), lambda fh: fh.write(text), binary=False)
        for name, fn in figures.items():
            save_figure(fn(res), st.path(target / name), force=True)
    return {name: Path(target) / name for name in FILES}
