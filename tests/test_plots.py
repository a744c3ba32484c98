"""Tests of hysfuzz.plots: the figures hold the data they claim (Figs 2, 4-11 of the paper)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from hysfuzz import BacklashLike, ParameterError, examples, plots, simulate

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def runs():
    """Two short sampled runs of example 1 (every controller of the scenario, then a second IAFC seed)."""
    sc = examples.example1()
    res = [simulate(sc, c, mode="sampled", T=0.5, dt=1e-3) for c in sc.controllers]
    res.append(simulate(examples.example1(seed=1), "iafc", mode="sampled", T=0.5, dt=1e-3))
    return res


def _xy(line):
    return np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)


def test_tracking_lines_are_reference_then_outputs(runs):
    fig = plots.plot_tracking(*runs)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    lines = ax.get_lines()
    assert len(lines) == 1 + len(runs)
    t, ym = _xy(lines[0])
    np.testing.assert_array_equal(t, runs[0].t)
    np.testing.assert_array_equal(ym, runs[0].r[:, 0])
    assert lines[0].get_linestyle() == "--"
    for line, r in zip(lines[1:], runs, strict=True):
        t, y = _xy(line)
        np.testing.assert_array_equal(t, r.t)
        np.testing.assert_array_equal(y, r.x[:, 0])
    assert ax.get_xlabel() == "t (s)"
    assert "(rad)" in plots.plot_tracking(runs[0], y_unit="rad").axes[0].get_ylabel()


def _points_under_legend(fig) -> int:
    """How many data points of the axes' lines the legend covers (display coordinates, after a draw)."""
    fig.draw_without_rendering()
    (ax,) = fig.axes
    box = ax.get_legend().get_window_extent()
    xy = np.vstack([ax.transData.transform(line.get_xydata()) for line in ax.get_lines()])
    return int(np.sum((xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)))


def test_tracking_legend_hides_no_data(runs):
    # the lines fill the axes (a sine of amplitude 0.5 from 0 to T): the legend stands beside them (#17)
    fig = plots.plot_tracking(*runs)
    assert _points_under_legend(fig) == 0
    ax = fig.axes[0]
    ax.legend(loc="center left")  # where "best" put it for example 1's 20-s run: over the transient
    assert _points_under_legend(fig) > 0


def test_control_error_and_loop_data(runs):
    ctrl = plots.plot_control(*runs).axes[0].get_lines()
    err = plots.plot_error(*runs).axes[0].get_lines()
    loop = plots.plot_loop(*runs).axes[0].get_lines()
    for k, r in enumerate(runs):
        np.testing.assert_array_equal(_xy(ctrl[k])[1], r.u)
        np.testing.assert_array_equal(_xy(err[k])[1], r.r[:, 0] - r.x[:, 0])  # e1 = y_m - y
        x, y = _xy(loop[k])
        np.testing.assert_array_equal(x, r.u)
        np.testing.assert_array_equal(y, r.omega)


def test_labels_default_to_controller_names(runs):
    fig = plots.plot_error(*runs)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert texts == [r.controller.upper() for r in runs]
    fig = plots.plot_error(*runs, labels=[f"run {i}" for i in range(len(runs))])
    assert fig.axes[0].get_legend().get_texts()[0].get_text() == "run 0"


def test_into_given_axes(runs):
    fig = Figure()
    ax = fig.add_subplot()
    assert plots.plot_tracking(runs[0], ax=ax) is fig
    assert len(ax.get_lines()) == 2


def test_bad_input():
    with pytest.raises(ParameterError, match="at least one"):
        plots.plot_tracking()
    with pytest.raises(ParameterError, match="SimulationResult"):
        plots.plot_error(np.zeros(3))
    with pytest.raises(ParameterError, match="alphas"):
        plots.plot_fig4(alphas=[1.0, -1.0])
    with pytest.raises(ParameterError, match="u_s"):
        plots.plot_fig2(u_s=0.0)


def test_fig2_branches_solve_the_model():
    """Each branch of Fig. 2 satisfies (2) divided by du/dt: dw/du = +-alpha (c u - w) + B (a derivation)."""
    m = BacklashLike(alpha=1.0, B=0.345, c=3.1635)
    fig = plots.plot_fig2(m, u_s=10.0, n=20001)
    assert len(fig.axes) == 2  # (a) alpha > 0, (b) alpha < 0
    for ax, alpha in zip(fig.axes, (1.0, -1.0), strict=True):
        lines = ax.get_lines()
        for line, s in zip(lines[:2], (1.0, -1.0), strict=True):
            u, w = _xy(line)
            dwdu = np.gradient(w, u)
            expected = s * alpha * (m.c * u - w) + m.B
            np.testing.assert_allclose(dwdu[5:-5], expected[5:-5], atol=1e-5)
        # the asymptotes of Lemma 1: w = c u -+ (c - B)/alpha
        u, lo = _xy(lines[2])
        np.testing.assert_allclose(lo, m.c * u - (m.c - m.B) / alpha)
    # initial rest: the ascending branch (7) passes through w(0) = (B - c)/alpha (1 - K) with K of (7)
    u, w = _xy(fig.axes[0].get_lines()[0])
    K = 2 * np.exp(-10.0) - np.exp(-20.0)
    np.testing.assert_allclose(np.interp(0.0, u, w), (m.B - m.c) * (1 - K), atol=1e-6)


def test_fig4_displacement_settles_on_the_bound():
    """d(u) = w - c u approaches -sgn(u')(c - B)/alpha (Lemma 1) within 2 rho exp(-alpha |du|) after a reversal.

    At every zero crossing of u = 10 sin(2.5 t) the input has moved 10 since its last reversal, so by the exact
    solution of (2) over a monotone input, |d - bound| <= 2 rho e^{-10 alpha} with rho = (c - B)/alpha.
    """
    alphas = (0.5, 1.0, 2.0)
    fig = plots.plot_fig4(alphas, T=10.0, n=40001)
    lines = fig.axes[0].get_lines()
    assert len(lines) == 2 * len(alphas)
    c, B = 1.345, 0.345
    for k, alpha in enumerate(alphas):
        t, d = _xy(lines[2 * k])
        _, bound = _xy(lines[2 * k + 1])
        rho = (c - B) / alpha
        np.testing.assert_allclose(bound, -np.sign(np.cos(2.5 * t)) * rho)
        zeros = np.arange(1, 8) * np.pi / 2.5  # zero crossings of u in 0-10 s
        idx = np.searchsorted(t, zeros)
        assert np.all(np.abs(d[idx] - bound[idx]) <= 2 * rho * np.exp(-10 * alpha) * 1.01 + 1e-9)
        assert np.max(np.abs(d)) <= rho * (1 + 1e-9)  # Lemma 1: |d| never exceeds rho from initial rest
        # d is w - c u of the model's own response
        u = 10 * np.sin(2.5 * t)
        np.testing.assert_allclose(d, BacklashLike(alpha, B, c).response(u) - c * u, atol=1e-9)


def test_only_figure_modules_import_matplotlib():
    """The architecture's wall: only the figure modules (plots.py, *_plots.py), the CLI package (which picks
    the Agg backend) and the tuner (hysfuzz.tuning, its live figure; above the plots floor) import matplotlib;
    nothing on the floors below (models, controllers, simulation, codegen) does
    (python-control itself may)."""
    offenders = [
        str(p.relative_to(ROOT)) for p in (ROOT / "hysfuzz").rglob("*.py")
        if p.name != "plots.py" and not p.name.endswith("_plots.py") and p.parent.name not in ("cli", "tuning")
        and re.search(r"^\s*(import|from)\s+matplotlib", p.read_text(), re.MULTILINE)
    ]
    assert offenders == []
