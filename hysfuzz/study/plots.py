"""Figures of the hysteresis models and of :func:`hysfuzz.study.runs.hysteresis_study` (matplotlib, OO API).

Every function returns a :class:`matplotlib.figure.Figure`; nothing is shown. :func:`save_figure` writes one
atomically.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .._io import atomic_write
from ..hysteresis import HysteresisModel
from .runs import HysteresisStudy

__all__ = ["test_input", "model_loop_figure", "loops_figure", "study_figure", "save_figure"]


def test_input(n: int = 3000, amplitude: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """A sinusoid of decreasing amplitude (``amplitude`` down to a quarter of it over three periods), from 0.

    Its nested loops show both the major loop and minor loops. Returns ``(t, u)``.
    """
    t = np.linspace(0.0, 6.0 * np.pi, n)
    return t, amplitude * (1.0 - 0.75 * t / t[-1]) * np.sin(t)


def _loop_axes(ax: Any, model: HysteresisModel, nominal: HysteresisModel | None, u: np.ndarray, title: str) -> None:
    if nominal is not None and nominal is not model:
        ax.plot(u, nominal.response(u), color="0.7", lw=1.0, ls="--", label="backlash-like (nominal)")
    ax.plot(u, model.response(u), color="C0", lw=1.2, label=title)
    try:
        c = model.slope
        ax.plot(u, c * u, color="C3", lw=0.6, ls=":", label=f"c u, c = {c:.4g}")
    except Exception:  # a Duhem model without a slope
        pass
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("u")
    ax.set_ylabel("w")
    ax.grid(True, lw=0.3)


def model_loop_figure(model: HysteresisModel, nominal: HysteresisModel | None = None, *, title: str | None = None,
                      amplitude: float = 2.0, figsize: tuple[float, float] = (4.0, 3.0)) -> Figure:
    """One model's loops for :func:`test_input`, with the nominal model dashed (the docs' loop plots)."""
    fig = Figure(figsize=figsize, layout="constrained")
    ax = fig.add_subplot()
    _, u = test_input(amplitude=amplitude)
    _loop_axes(ax, model, nominal, u, title or type(model).__name__)
    ax.legend(fontsize=6, loc="upper left")
    return fig


def loops_figure(models: dict[str, HysteresisModel], nominal: HysteresisModel | None = None, *,
                 amplitude: float = 2.0) -> Figure:
    """A panel per model: its loops for :func:`test_input`, the nominal model dashed."""
    n = len(models)
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(3.4 * cols, 2.8 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    _, u = test_input(amplitude=amplitude)
    for ax, (nm, m) in zip(axes.flat, models.items(), strict=False):
        _loop_axes(ax, m, nominal, u, nm)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=6, loc="upper left")
    return fig


def study_figure(study: HysteresisStudy, *, mode: str | None = None, amplitude: float = 2.0) -> Figure:
    """The study's figure: per model (columns), its open-loop loops (top) and the closed-loop (u, w) path of
    every controller (middle) and the tracking errors (bottom), for one simulation ``mode`` (default the
    first run's)."""
    mode = study.runs[0].mode if mode is None and study.runs else mode
    names = list(study.models)
    nominal = study.models.get("backlash_like")
    fig = Figure(figsize=(2.9 * len(names), 7.5), layout="constrained")
    axes = fig.subplots(3, len(names), squeeze=False)
    _, u = test_input(amplitude=amplitude)
    for j, nm in enumerate(names):
        _loop_axes(axes[0, j], study.models[nm], nominal, u, nm)
        for k, r in enumerate(x for x in study.runs if x.model == nm and x.mode == mode):
            lab = f"{r.controller}" + ("" if r.status == "ok" else " (failed)")
            axes[1, j].plot(r.u, r.omega, lw=0.5, color=f"C{k}", label=lab)
            axes[2, j].semilogy(r.t, np.abs(r.e) + 1e-12, lw=0.6, color=f"C{k}", label=lab)
        axes[1, j].set_xlabel("u")
        axes[1, j].set_ylabel("w")
        axes[1, j].set_title("closed loop", fontsize=8)
        axes[2, j].set_xlabel("t (s)")
        axes[2, j].set_ylabel("|e| = |y_m - y|")
        axes[2, j].set_ylim(1e-6, 1.0)
        for ax in axes[1:, j]:
            ax.grid(True, lw=0.3)
            ax.legend(fontsize=6)
    axes[0, 0].legend(fontsize=6, loc="upper left")
    fig.suptitle(f"{study.scenario}: controllers designed for the backlash-like model ({mode} mode)", fontsize=10)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike, *, force: bool = False, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` atomically (temporary file, then rename); no overwrite unless ``force``."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return atomic_write(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi), force=force)
