"""Logs made by scipy, not by hysfuzz, for the identification tests (pytest puts ``tests/`` on ``sys.path``).

The logs are produced by an independent integration of the paper's (2) and of the plant (1), with the input held
over each sample (what a digital controller applies): at every sample the hysteresis jumps along (2) written in u,
d omega / du = alpha sgn(du) (c u - omega) + B (scipy ``solve_ivp`` in u), then the plant runs with w held (for
the linear plant the exact matrix exponential of scipy.linalg).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import hysfuzz as hf

TRUE = {"a1": 4.0, "a2": 1.5, "alpha": 1.0, "c": 3.1635, "B": 0.345}
START = {"a1": 5.0, "a2": 1.2, "alpha": 1.3, "c": 2.8, "B": 0.3}
NAMES = ["a1", "a2", "alpha", "c", "B"]
TS, N = 0.01, 600  # 6 s at 100 Hz
NOISE = 1e-3


def build(a1=START["a1"], a2=START["a2"], alpha=START["alpha"], B=START["B"], c=START["c"], b=1.0):
    """The own-file builder the tests identify: x2' = -a1 x1 - a2 x2 + b w, w backlash-like (2)."""
    hyst = hf.BacklashLike(alpha=alpha, B=B, c=c)
    plant = hf.Plant(2, F=lambda x, t: -a1 * x[0] - a2 * x[1], g=lambda x, t: b, hysteresis=hyst, name="linear")
    return hf.Scenario(name="linear", plant=plant, reference=hf.sinusoid(0.5, 1.0), x0=[0.0, 0.0], T=1.0)


def make_input(n=N, ts=TS):
    t = np.arange(n + 1) * ts
    return t, 1.2 * np.sin(2 * np.pi * 0.4 * t) + 0.5 * np.sin(2 * np.pi * 1.3 * t + 1.0)


def jump(w, u_prev, u_next, dwdu):
    """omega after u moves monotonically from u_prev to u_next: (2) in u, by scipy (independent of hysfuzz)."""
    if u_next == u_prev:
        return w
    s = np.sign(u_next - u_prev)
    sol = solve_ivp(lambda uu, ww: dwdu(uu, ww, s), (u_prev, u_next), [w], rtol=1e-12, atol=1e-14)
    return float(sol.y[0, -1])


def backlash_dwdu(alpha, B, c):
    return lambda uu, ww, s: alpha * s * (c * uu - ww) + B  # (2) divided by du/dt


def linear_log(t, u, a1, a2, b, dwdu, w0=0.0):
    """x, w of x1' = x2, x2' = -a1 x1 - a2 x2 + b w, w of ``dwdu``, u held over each sample (exact expm)."""
    ts = t[1] - t[0]
    A = np.array([[0.0, 1.0], [-a1, -a2]])
    M = expm(np.block([[A, np.array([[0.0], [b]])], [np.zeros((1, 3))]]) * ts)
    Ad, Bd = M[:2, :2], M[:2, 2]
    x = np.zeros((t.size, 2))
    w = np.zeros(t.size)
    wk, u_prev = w0, 0.0
    for k in range(t.size):
        wk = jump(wk, u_prev, u[k], dwdu)
        w[k], u_prev = wk, u[k]
        if k + 1 < t.size:
            x[k + 1] = Ad @ x[k] + Bd * wk
    return x, w


@functools.cache
def truth():
    t, u = make_input()
    x, w = linear_log(t, u, TRUE["a1"], TRUE["a2"], 1.0, backlash_dwdu(TRUE["alpha"], TRUE["B"], TRUE["c"]))
    return t, u, x, w


def noisy(seed, log=None):
    """The true log (default :func:`truth`) with white noise of std NOISE on y, from default_rng(seed)."""
    t, u, x, _ = log or truth()
    return {"t": t, "u": u, "y": x[:, 0] + NOISE * np.random.default_rng(seed).standard_normal(t.size)}


def bouc_wen_dwdu(k=3.0, a=0.3, A=1.0, beta=0.5, gamma=0.5):
    """Bouc-Wen: w = a k u + (1 - a) k z, dz/du = A - |z| (beta s sgn z + gamma) (n = 1), as dw/du."""
    def dwdu(uu, ww, s):
        z = (ww - a * k * uu) / ((1 - a) * k)
        return a * k + (1 - a) * k * (A - abs(z) * (beta * s * np.sign(z) + gamma))
    return dwdu


@functools.cache
def bouc_wen_truth():
    t, u = make_input()
    x, w = linear_log(t, u, TRUE["a1"], TRUE["a2"], 1.0, bouc_wen_dwdu())
    return t, u, x, w
