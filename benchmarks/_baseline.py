"""The closed loop of example 1 (continuous mode) transcribed in numpy: the baselines' right-hand side.

Independent of the package's CasADi code on purpose (a baseline, not package code): plant (31), backlash-like
hysteresis (2) driven by the actuator state ``tau u' = u_cmd - u``, the IAFC (20)-(21) and the adaptive laws
(26)-(27). The controller's sgn(du/dt) is the documented continuous direction detector (``hysfuzz.simulation``,
``hysfuzz.controllers.base``): with ``v`` the uncompensated command (the law with s = 0), a play operator p of
half-width ``band`` on v, relaxed with time constant ``tau_s``,
``p' = (clip(p, v - band, v + band) - p) / tau_s``, and ``s = sat((v - p) / width)`` (the controller's
``direction_width``, by default the band).

State: ``[x1, x2, omega, u, theta_f (25), theta_g (9), p]`` (the layout of hysfuzz's continuous mode; p(0) = u0 = 0).
"""

from __future__ import annotations

import numpy as np

ALPHA, B, C = 1.0, 0.345, 3.1635
D = (C - B) / ALPHA  # Lemma 1 bound, the IAFC's d
A_REF, W_REF = 0.5, 2.3
CF = np.array([-10.0, -5.0, 0.0, 5.0, 10.0])
CG = np.array([1.0, 1.5, 3.0])
KFB = np.array([1.0, 10.0])  # k^T e = k2 e + k1 e' with k = [10, 1]
PB = np.array([25.0, 5.0])  # P b, P = [[255, 25], [25, 5]]
GAMMA1, GAMMA2, BETA = 35.0, 1.0, 1.0


def _memberships(xi: float, centres: np.ndarray) -> np.ndarray:
    a = -0.5 * (xi - centres) ** 2
    m = np.exp(a - a.max())
    return m / m.sum()


def basis(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Grid fuzzy basis (17), last input fastest, Gaussian width 1 (32)."""
    return np.outer(_memberships(x[0], centres), _memberships(x[1], centres)).ravel()


N_STATES = 39


def make_rhs(a: float = 1.0, tau: float = 1e-3, width: float = 0.1, tau_s: float | None = None,
             band: float = 0.1):
    """``rhs(t, X) -> Xdot`` of the continuous closed loop of example 1 (numpy, 39 states).

    Defaults are hysfuzz's: ``tau = 1e-3``, ``tau_s = tau``, ``band`` and ``width`` the IAFC's
    ``direction_band`` and ``direction_width`` (0.1 both).
    """
    tau_s = tau if tau_s is None else tau_s

    def rhs(t: float, X: np.ndarray) -> np.ndarray:
        x = X[:2]
        omega, ua = X[2], X[3]
        th_f, th_g, pv = X[4:29], X[29:38], X[38]
        sn, cs = np.sin(W_REF * t), np.cos(W_REF * t)
        r = np.array([A_REF * sn, A_REF * W_REF * cs, -A_REF * W_REF**2 * sn])
        xi, eta = basis(x, CF), basis(x, CG)
        e = r[:2] - x
        f_hat, g_hat = th_f @ xi, th_g @ eta
        p = e @ PB
        base = (-f_hat + r[2] + KFB @ e) / (C * g_hat)
        v = base + BETA * r[0]  # the law with s = 0
        s = min(max((v - pv) / width, -1.0), 1.0) if width > 0 else float(np.sign(v - pv))
        u_iafc = base + s * D / C
        u = u_iafc + BETA * r[0]
        uadot = (u - ua) / tau
        out = np.empty(N_STATES)
        out[0] = x[1]
        out[1] = a * (1 - np.exp(-x[1])) / (1 + np.exp(-x[1])) + (2 + np.sin(x[0] * x[1])) * omega
        out[2] = ALPHA * abs(uadot) * (C * ua - omega) + B * uadot
        out[3] = uadot
        out[4:29] = -GAMMA1 * p * xi
        out[29:38] = -GAMMA2 * p * eta * (C * u_iafc + C * BETA * r[0] - s * D)
        out[38] = (min(max(pv, v - band), v + band) - pv) / tau_s
        return out

    return rhs


def initial_state(seed: int = 0) -> np.ndarray:
    """x(0) = [0.3, 0], omega(0) = u(0) = 0, theta_f(0), theta_g(0) uniform in [0, 1] from default_rng(seed), p(0) = 0.
    """
    rng = np.random.default_rng(seed)
    return np.concatenate([[0.3, 0.0, 0.0, 0.0], rng.uniform(0, 1, 25), rng.uniform(0, 1, 9), [0.0]])


def mse(t: np.ndarray, x1: np.ndarray) -> float:
    """Mean square tracking error (34) on the grid."""
    return float(np.mean((A_REF * np.sin(W_REF * t) - x1) ** 2))
