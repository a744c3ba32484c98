"""Long runs (#8): parameter drift of the plain adaptive laws under a bounded disturbance, the robust
modifications that stop it, and example 1 over 600 s in both modes.

The 600-s runs take about 3 minutes together, beyond the suite's budget: they are marked
``slow`` and run only when asked for, ``HYSFUZZ_LONG=1 python -m pytest -m slow tests/test_long_run.py``
(docs/failure-modes.md records their measured result). The drift test (about 10 s) runs by default.
"""

from __future__ import annotations

import os

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz.errors import SimulationError

SC = h.examples.example1()
CTRL = SC.controller("iafc")
LONG = pytest.mark.skipif(not os.environ.get("HYSFUZZ_LONG"), reason="600-s runs: set HYSFUZZ_LONG=1")
PROJ = h.Projection(eps=0.1, M_g=4.0, M_f=15.0)


def _disturbed() -> h.Scenario:
    """Example 1 with a bounded disturbance d(t) = sin(7 t), |d| <= 1, added to the plant's last equation."""
    p = SC.plant
    plant = h.Plant(2, F=lambda x, t: p.F(x, t), g=lambda x, t: p.g(x, t), hysteresis=p.hysteresis,
                    disturbance=lambda x, t: ca.sin(7.0 * t), name="example1_disturbed")
    return SC.replace(plant=plant, name="example1_disturbed")


def _window_max(r, a, b, v):
    m = (r.t >= a) & (r.t <= b)
    return float(v[m].max())


@pytest.fixture(scope="module")
def drift_runs():
    sc = _disturbed()
    kw = dict(mode="sampled", T=300.0, dt=5e-3)
    sigma = 0.01
    plain = h.simulate(sc, CTRL, **kw)
    leaky = h.simulate(sc, CTRL.replace(modification=h.Modification(sigma=sigma)), **kw)
    return plain, leaky, sigma


def test_plain_law_drifts(drift_runs):
    plain, _, _ = drift_runs
    ng = np.linalg.norm(plain.theta_g, axis=1)
    # |theta_g| keeps growing: every 50-s window reaches a higher maximum than the one before it
    peaks = [_window_max(plain, a, a + 50, ng) for a in range(50, 300, 50)]
    assert all(b > a for a, b in zip(peaks, peaks[1:], strict=False)), peaks
    assert ng[-1] > ng[0]


def test_sigma_modification_keeps_parameters_bounded(drift_runs):
    plain, leaky, sigma = drift_runs
    assert leaky.status == "ok"
    c = CTRL
    p = leaky.diagnostics["ePb"]
    v = c.c * leaky.diagnostics["u_iafc"] + c.c * c.beta * leaky.y_ref - leaky.s * c.d  # the multiplier of (27)
    # derivation: theta+ = (1 - Ts gamma sigma) theta - Ts gamma p eta v with |eta| <= 1 (non-negative, sums
    # to one) gives |theta_k| <= max(|theta_0|, max_j |p_j v_j| / sigma) for every k; the same for theta_f with v = 1
    ng, nf = np.linalg.norm(leaky.theta_g, axis=1), np.linalg.norm(leaky.theta_f, axis=1)
    assert ng.max() <= max(ng[0], np.abs(p * v).max() / sigma) * (1 + 1e-12)
    assert nf.max() <= max(nf[0], np.abs(p).max() / sigma) * (1 + 1e-12)
    # and, unlike the plain law (test above), no growth: the second half stays below the first half's maximum
    assert _window_max(leaky, 150, 300, ng) <= _window_max(leaky, 0, 150, ng)
    assert _window_max(leaky, 150, 300, nf) <= _window_max(leaky, 0, 150, nf)
    # at the price of a small bias only: the tracking error stays of the plain law's size
    assert leaky.mse(after=200) < 2 * plain.mse(after=200) + 1e-6


@pytest.mark.slow
@LONG
@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_example1_600s_with_projection(mode):
    r = h.simulate(SC, CTRL.replace(projection=PROJ), mode=mode, T=600.0)
    assert r.status == "ok" and r.t[-1] == pytest.approx(600.0)
    tol = 1e-6  # continuous: the projection holds up to the integration tolerance; sampled: exactly
    assert np.linalg.norm(r.theta_g, axis=1).max() <= PROJ.M_g + tol
    assert np.linalg.norm(r.theta_f, axis=1).max() <= PROJ.M_f + tol
    assert r.theta_g.min() >= PROJ.eps - tol
    assert r.mse(after=580.0) < SC.paper_mse["iafc"]  # tracking at least as good as the paper's 20-s figure


@pytest.mark.slow
@LONG
def test_example1_600s_plain_sampled():
    r = h.simulate(SC, CTRL, mode="sampled", T=600.0)
    assert r.status == "ok" and r.diagnostics["g_hat"].min() > 0.1
    assert r.mse(after=580.0) < SC.paper_mse["iafc"]


@pytest.mark.slow
@LONG
def test_example1_plain_continuous_fails_by_ghat_drift():
    # the paper's law without projection, integrated by CVODES: theta_g drifts until g-hat crosses 0 (t ~ 241.5 s)
    with pytest.raises(SimulationError) as info:
        h.simulate(SC, CTRL, mode="continuous", T=600.0, max_num_steps=20_000)
    err = info.value
    assert 200.0 < err.time < 300.0
    assert abs(err.state["g_hat"]) < 0.05
    g = err.partial.diagnostics["g_hat"]
    assert g[err.partial.t <= 200.0].min() > 0.1  # a slow drift, not a start-up fault
    assert err.partial.t[-1] > 241.0  # kept up to the stall, not lost with its 1-s chunk
