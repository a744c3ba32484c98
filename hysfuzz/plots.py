"""Figures of the paper drawn from simulation results and from the hysteresis model (the only matplotlib module).

Every function returns a :class:`matplotlib.figure.Figure` built with matplotlib's object-oriented API (no
pyplot state, no ``show()``); the caller saves or displays it. Functions drawing results take several
:class:`~hysfuzz.SimulationResult` objects so that controllers can be compared on one axes, as in the paper.

================================  =====================================================================
function                          paper figure
================================  =====================================================================
:func:`plot_tracking`             output y vs reference y_m: Figs 5 (example 1), 8 (example 2), 10 (example 3)
:func:`plot_control`              control input u(t): Fig. 6 (example 1)
:func:`plot_error`                tracking error e1(t) = y_m - y: Figs 7, 9, 11
:func:`plot_loop`                 hysteresis loop w vs u of a closed-loop run (not in the paper)
:func:`plot_fig2`                 Fig. 2: the branches (7)-(8) of the backlash-like loop
:func:`plot_fig4`                 Fig. 4: the displacement d(u) = w - c u for u = 10 sin(2.5 t)
================================  =====================================================================
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ._validate import finite_vector, positive
from .errors import ParameterError
from .hysteresis import BacklashLike
from .simulation import SimulationResult

__all__ = ["plot_tracking", "plot_control", "plot_error", "plot_loop", "plot_fig2", "plot_fig4"]

#: the Fig. 4 parameters printed in the paper (Assumption 2)
FIG4_B, FIG4_C = 0.345, 1.345
FIG4_ALPHAS = (0.5, 1.0, 2.0, 5.0)


def _check_results(results: Sequence[Any]) -> list[SimulationResult]:
    if not results:
        raise ParameterError("give at least one SimulationResult to plot")
    for i, r in enumerate(results):
        if not isinstance(r, SimulationResult):
            raise ParameterError(f"results[{i}] must be a SimulationResult (got {type(r).__name__})")
    return list(results)


def _labels(results: Sequence[SimulationResult], labels: Sequence[str] | None) -> list[str]:
    if labels is None:
        return [(r.controller or f"run {i + 1}").upper() for i, r in enumerate(results)]
    labels = [str(x) for x in labels]
    if len(labels) != len(results):
        raise ParameterError(f"labels must have one entry per result (got {len(labels)} for {len(results)})")
    return labels


def _axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def _title(results: Sequence[SimulationResult], what: str, title: str | None) -> str:
    if title is not None:
        return title
    name = results[0].scenario
    return f"{name}: {what}" if name else what


def _finish(ax: Axes, xlabel: str, ylabel: str, title: str, legend_loc: str = "best") -> None:
    """Labels, title, grid and legend: the look every figure of this module shares.

    ``legend_loc="outside right"`` puts the legend beside the axes, for a figure whose lines fill the axes
    (the tracking figure: an inside legend hides the start-up transient the MSE is made of).
    """
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if legend_loc == "outside right":
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small")
    else:
        ax.legend(loc=legend_loc, fontsize="small")


def plot_tracking(
    *results: SimulationResult,
    labels: Sequence[str] | None = None,
    y_unit: str = "",
    title: str | None = None,
    ax: Axes | None = None,
    figsize: tuple[float, float] = (6.4, 3.6),
) -> Figure:
    """Output y = x1 of each run against the reference y_m (dashed): the paper's Figs 5, 8 and 10.

    Parameters
    ----------
    *results : SimulationResult
        One or more runs of the same scenario (e.g. IAFC and ABC); the reference is taken from the first.
    labels : sequence of str, optional
        Legend entries, one per result (default: the controller names in upper case).
    y_unit : str
        Unit of the output for the axis label (``"rad"`` for examples 2 and 3; empty: dimensionless).
    title : str, optional
        Axes title (default ``"<scenario>: output vs reference"``).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes instead of a new figure.
    figsize : tuple of float
        Size (inches) of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Lines in order: y_m (dashed, black), then y of each result.
    """
    results = _check_results(results)
    names = _labels(results, labels)
    fig, ax = _axes(ax, figsize)
    ref = results[0]
    ax.plot(ref.t, ref.y_ref, "k--", lw=1.2, label="reference $y_m$")
    for r, nm in zip(results, names, strict=True):
        ax.plot(r.t, r.y, lw=1.0, label=f"{nm} $y$")
    _finish(ax, "t (s)", f"output $y$, reference $y_m${_unit(y_unit)}", _title(results, "output vs reference", title),
            legend_loc="outside right")
    return fig


def plot_control(
    *results: SimulationResult,
    labels: Sequence[str] | None = None,
    u_unit: str = "",
    title: str | None = None,
    ax: Axes | None = None,
    figsize: tuple[float, float] = (6.4, 3.6),
) -> Figure:
    """Control input u(t), the input of the hysteresis, of each run: the paper's Fig. 6.

    Parameters
    ----------
    *results : SimulationResult
        One or more runs; each draws its ``u`` (the actuator state in continuous mode, the held value in
        sampled mode).
    labels : sequence of str, optional
        Legend entries (default: the controller names in upper case).
    u_unit : str
        Unit of u for the axis label (empty: dimensionless).
    title : str, optional
        Axes title (default ``"<scenario>: control input"``).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes instead of a new figure.
    figsize : tuple of float
        Size (inches) of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        One line per result, in order.
    """
    results = _check_results(results)
    names = _labels(results, labels)
    fig, ax = _axes(ax, figsize)
    for r, nm in zip(results, names, strict=True):
        ax.plot(r.t, r.u, lw=0.9, label=nm)
    _finish(ax, "t (s)", f"control input $u${_unit(u_unit)}", _title(results, "control input", title))
    return fig


def plot_error(
    *results: SimulationResult,
    labels: Sequence[str] | None = None,
    y_unit: str = "",
    title: str | None = None,
    ax: Axes | None = None,
    figsize: tuple[float, float] = (6.4, 3.6),
) -> Figure:
    """Tracking error e1 = y_m - y (the paper's sign) of each run: the paper's Figs 7, 9 and 11.

    Parameters
    ----------
    *results : SimulationResult
        One or more runs.
    labels : sequence of str, optional
        Legend entries (default: the controller names in upper case).
    y_unit : str
        Unit of the output for the axis label.
    title : str, optional
        Axes title (default ``"<scenario>: tracking error"``).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes instead of a new figure.
    figsize : tuple of float
        Size (inches) of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        One line per result, in order, then the zero line.
    """
    results = _check_results(results)
    names = _labels(results, labels)
    fig, ax = _axes(ax, figsize)
    for r, nm in zip(results, names, strict=True):
        ax.plot(r.t, r.e, lw=0.9, label=nm)
    ax.axhline(0.0, color="k", lw=0.6)
    _finish(ax, "t (s)", f"tracking error $e_1 = y_m - y${_unit(y_unit)}", _title(results, "tracking error", title))
    return fig


def plot_loop(
    *results: SimulationResult,
    labels: Sequence[str] | None = None,
    u_unit: str = "",
    title: str | None = None,
    ax: Axes | None = None,
    figsize: tuple[float, float] = (4.8, 4.0),
) -> Figure:
    """The hysteresis loop of a closed-loop run: its output w against its input u (paper (2)).

    Parameters
    ----------
    *results : SimulationResult
        One or more runs; each draws ``omega`` against ``u``.
    labels : sequence of str, optional
        Legend entries (default: the controller names in upper case).
    u_unit : str
        Unit of u and w for the axis labels.
    title : str, optional
        Axes title (default ``"<scenario>: hysteresis loop"``).
    ax : matplotlib.axes.Axes, optional
        Draw into this axes instead of a new figure.
    figsize : tuple of float
        Size (inches) of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        One line (x = u, y = w) per result, in order.
    """
    results = _check_results(results)
    names = _labels(results, labels)
    fig, ax = _axes(ax, figsize)
    for r, nm in zip(results, names, strict=True):
        ax.plot(r.u, r.omega, lw=0.8, label=nm)
    _finish(ax, f"hysteresis input $u${_unit(u_unit)}", f"hysteresis output $w${_unit(u_unit)}",
            _title(results, "hysteresis loop", title))
    return fig


def plot_fig2(
    model: BacklashLike | None = None,
    u_s: float = 10.0,
    *,
    both_signs: bool = True,
    n: int = 401,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    r"""The paper's Fig. 2: the loop w vs u of the backlash-like hysteresis from its branches (7)-(8).

    Each panel draws the ascending branch (7) (:math:`\dot u > 0`) and the descending branch (8)
    (:math:`\dot u < 0`) of :meth:`BacklashLike.explicit` over :math:`-u_s \le u \le u_s` from initial rest,
    with the asymptotes :math:`w = c u \mp (c - B)/\alpha` (Lemma 1) dotted.

    Parameters
    ----------
    model : BacklashLike, optional
        The model (default: the paper's alpha = 1, B = 0.345, c = 3.1635).
    u_s : float
        Input bound :math:`u_s > 0` (units of u; the paper: 10).
    both_signs : bool
        Also draw panel (b) with the sign of alpha reversed (clockwise loop), as the paper's Fig. 2 (b).
    n : int
        Number of points per branch.
    figsize : tuple of float, optional
        Figure size (inches).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per sign of alpha; in each, lines in order: branch (7), branch (8), then the two asymptotes.
    """
    if model is None:
        model = BacklashLike(alpha=1.0, B=0.345, c=3.1635)
    if not isinstance(model, BacklashLike):
        raise ParameterError(f"model must be a BacklashLike (got {type(model).__name__})")
    u_s = positive("u_s", u_s)
    if not isinstance(n, int) or n < 2:
        raise ParameterError(f"n must be an integer >= 2 (got {n!r})")
    models = [model]
    if both_signs:
        models.append(BacklashLike(alpha=-model.alpha, B=model.B, c=model.c))
    fig = Figure(figsize=figsize or (4.8 * len(models), 4.0), layout="constrained")
    axes = fig.subplots(1, len(models), squeeze=False)[0]
    u = np.linspace(-u_s, u_s, n)
    for k, (ax, m) in enumerate(zip(axes, models, strict=True)):
        ax.plot(u, m.explicit(u, 1.0, u_s), lw=1.2, label=r"(7): $\dot u > 0$")
        ax.plot(u, m.explicit(u, -1.0, u_s), lw=1.2, label=r"(8): $\dot u < 0$")
        rho = (m.c - m.B) / m.alpha
        ax.plot(u, m.c * u - rho, "k:", lw=0.8, label=r"$c u \mp (c - B)/\alpha$")
        ax.plot(u, m.c * u + rho, "k:", lw=0.8)
        sense = "counter-clockwise" if m.alpha > 0 else "clockwise"
        ax.set_title(f"({'ab'[k]}) alpha = {m.alpha:g} ({sense})", fontsize="medium")
        ax.set_xlabel("input $u$")
        ax.set_ylabel(r"output $\omega(u)$")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize="small")
    fig.suptitle(f"Fig. 2: backlash-like hysteresis, B = {model.B:g}, c = {model.c:g}, $u_s$ = {u_s:g}",
                 fontsize="medium")
    return fig


def fig4_signals(
    alpha: float, B: float = FIG4_B, c: float = FIG4_C, T: float = 10.0, n: int = 4001
) -> dict[str, np.ndarray]:
    r"""The data of one curve of Fig. 4: t, u = 10 sin(2.5 t), d(u) = w - c u and the bound.

    ``d`` comes from :meth:`BacklashLike.displacement` (the exact response of (2) from initial rest);
    ``bound`` is :math:`-\mathrm{sgn}(\dot u)(c - B)/\alpha` with :math:`\dot u = 25\cos(2.5 t)`, the value d(u)
    tends to (Lemma 1).
    """
    model = BacklashLike(alpha=alpha, B=B, c=c)
    t = np.linspace(0.0, positive("T", T), n)
    u = 10.0 * np.sin(2.5 * t)
    d = model.displacement(u, omega0=0.0)
    bound = -np.sign(np.cos(2.5 * t)) * (c - B) / alpha
    return {"t": t, "u": u, "d": d, "bound": bound}


def plot_fig4(
    alphas: Sequence[float] = FIG4_ALPHAS,
    *,
    B: float = FIG4_B,
    c: float = FIG4_C,
    T: float = 10.0,
    n: int = 4001,
    figsize: tuple[float, float] = (6.4, 4.0),
) -> Figure:
    r"""The paper's Fig. 4: the hysteretic displacement d(u) = w - c u (3) for u = 10 sin(2.5 t), several alpha.

    Solid: :math:`d(u(t))` of (2) from initial rest (:meth:`BacklashLike.displacement`); dotted, same colour:
    :math:`-\mathrm{sgn}(\dot u)(c - B)/\alpha`, the value Lemma 1 says d approaches, which motivates the
    paper's Assumption 2 (d(u) = -sgn(u') d).

    Parameters
    ----------
    alphas : sequence of float
        The values of alpha (the paper does not print its values; default 0.5, 1, 2, 5), each > 0.
    B : float
        Parameter B of (2) (the paper's Fig. 4: B = 0.345).
    c : float
        Parameter c of (2) (the paper's Fig. 4: c = 1.345).
    T : float
        Time span (s).
    n : int
        Number of samples.
    figsize : tuple of float
        Figure size (inches).

    Returns
    -------
    matplotlib.figure.Figure
        Lines in order: for each alpha, d then its bound.
    """
    a = finite_vector("alphas", alphas)
    if a.size == 0 or np.any(a <= 0):
        raise ParameterError(f"alphas must be one or more positive values (got {list(a)})")
    fig = Figure(figsize=figsize, layout="constrained")
    ax = fig.add_subplot()
    for alpha in a:
        sig = fig4_signals(float(alpha), B, c, T, n)
        (line,) = ax.plot(sig["t"], sig["d"], lw=1.1, label=f"alpha = {alpha:g}")
        ax.plot(sig["t"], sig["bound"], ":", color=line.get_color(), lw=0.9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"displacement $d(u) = \omega - c u$")
    ax.set_title(f"Fig. 4: d(u) for u = 10 sin(2.5 t), B = {B:g}, c = {c:g} "
                 r"(dotted: $-\mathrm{sgn}(\dot u)(c - B)/\alpha$)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    return fig


def plot_formats() -> set[str]:
    """The file extensions matplotlib can save a figure as (``png``, ``pdf``, ``svg``, ``jpg``, ``eps``, ...).

    Used by the output checks (:func:`hysfuzz._preflight.check_file`) before any work: a plot target with
    another extension is refused at once instead of after the runs.
    """
    from matplotlib.backend_bases import FigureCanvasBase

    return set(FigureCanvasBase.get_supported_filetypes())
