"""Benchmark: ``hysfuzz.identify`` on 20 s of 1 kHz data with 5 unknowns, beside scipy ``least_squares``.

Run:  python benchmarks/identification.py [--seconds 20]

The log: x1' = x2, x2' = -a1 x1 - a2 x2 + w, w the backlash-like hysteresis (2) (alpha = 1, B = 0.345,
c = 3.1635), a1 = 4, a2 = 1.5, u a three-tone multisine held over each 1 ms sample, noise std 1e-4 on y. It is made
here in numpy, independently of the package: the plant by its exact zero-order-hold discretisation (scipy's
matrix exponential), the hysteresis by the solution of (2) written in u over each monotone increment (a linear
ODE in u, solved by hand). The unknowns (a1, a2, alpha, c, B) start 20-50 % off.

Both estimators minimise the same output error over the same estimation segment (the first 70 % of the log):

* hysfuzz: multiple shooting in CasADi, IPOPT with the Gauss-Newton Hessian (:mod:`hysfuzz.identification`);
* baseline: scipy ``least_squares`` (trust-region reflective, bounds alpha, B, c > 0, finite-difference
  Jacobian) on single shooting of the same model, simulated in numpy as above (the log's own generator).

Goal (issue #25): under 30 s on 2 cores, every estimate within 1 % of the truth.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import cpu_model  # noqa: E402

import hysfuzz as hf  # noqa: E402

TRUE = {"a1": 4.0, "a2": 1.5, "alpha": 1.0, "c": 3.1635, "B": 0.345}
START = {"a1": 5.0, "a2": 1.2, "alpha": 1.3, "c": 2.8, "B": 0.3}
NAMES = list(TRUE)
TS, NOISE, VALIDATION = 1e-3, 1e-4, 0.3


def build(a1=START["a1"], a2=START["a2"], alpha=START["alpha"], B=START["B"], c=START["c"]):
    """The model hysfuzz identifies: the unknowns are the builder's keywords, the defaults the start values."""
    plant = hf.Plant(2, F=lambda x, t: -a1 * x[0] - a2 * x[1], g=lambda x, t: 1.0,
                     hysteresis=hf.BacklashLike(alpha=alpha, B=B, c=c), name="bench")
    return hf.Scenario(name="bench", plant=plant, reference=hf.sinusoid(0.5, 1.0), x0=[0.0, 0.0], T=1.0)


def simulate(theta: np.ndarray, u: np.ndarray) -> np.ndarray:
    """y of the model at theta = (a1, a2, alpha, c, B), u held over each sample, from rest (numpy)."""
    a1, a2, alpha, c, B = theta
    M = expm(np.block([[np.array([[0.0, 1.0], [-a1, -a2]]), np.array([[0.0], [1.0]])], [np.zeros((1, 3))]]) * TS)
    Ad, Bd = M[:2, :2], M[:2, 2]
    # (2) in u over a monotone step of sign s: d omega/du = alpha s (c u - omega) + B, a linear ODE whose
    # solution is omega = c u + h + (omega_k - c u_k - h) exp(-alpha |du|), h = s (B - c) / alpha
    du = np.diff(np.concatenate(([0.0], u)))
    e = np.exp(-alpha * np.abs(du))
    h = np.sign(du) * (B - c) / alpha
    w = np.empty(u.size)
    v = 0.0  # v = omega - c u (rest at u = 0)
    for k in range(u.size):  # the displacement v relaxes towards h over each increment (h = 0, e = 1 at rest)
        v = h[k] + (v - h[k]) * e[k]
        w[k] = c * u[k] + v
    x = np.zeros(2)
    y = np.empty(u.size)
    for k in range(u.size):
        y[k] = x[0]
        x = Ad @ x + Bd * w[k]
    return y


def log(seconds: float, seed: int = 0) -> dict[str, np.ndarray]:
    """The log (module docstring)."""
    t = np.arange(int(round(seconds / TS)) + 1) * TS
    u = hf.excitation.multisine(t, [0.2, 0.5, 1.1], hf.excitation.reversal_amplitude(1.3))
    y = simulate(np.array([TRUE[n] for n in NAMES]), u)
    return {"t": t, "u": u, "y": y + NOISE * np.random.default_rng(seed).standard_normal(t.size)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    data = log(args.seconds)
    n = data["t"].size
    ne = int(round((1 - VALIDATION) * (n - 1)))
    print(f"{cpu_model()}; {n} samples ({args.seconds:g} s at {1 / TS:g} Hz), 5 unknowns, noise std {NOISE:g}")

    t0 = time.perf_counter()
    res = hf.identify(data, build, NAMES, validation=VALIDATION)
    t_hf = time.perf_counter() - t0

    theta0 = np.array([START[k] for k in NAMES])
    t0 = time.perf_counter()
    ls = least_squares(lambda th: simulate(th, data["u"][: ne + 1]) - data["y"][: ne + 1], theta0,
                       x_scale=np.abs(theta0), bounds=([-np.inf, -np.inf, 1e-9, 1e-9, 1e-9], np.inf), method="trf")
    t_ls = time.perf_counter() - t0

    print(f"{'':8} {'truth':>9} {'hysfuzz':>12} {'rel. error':>11} {'std error':>10} {'least_squares':>14} "
          f"{'rel. error':>11}")
    worst = 0.0
    for i, nm in enumerate(NAMES):
        e_hf = res.estimates[nm] / TRUE[nm] - 1
        e_ls = ls.x[i] / TRUE[nm] - 1
        worst = max(worst, abs(e_hf))
        print(f"{nm:8} {TRUE[nm]:9.5g} {res.estimates[nm]:12.7g} {e_hf:+11.2e} {res.std_errors[nm]:10.2e} "
              f"{ls.x[i]:14.7g} {e_ls:+11.2e}")
    print(f"hysfuzz.identify: {t_hf:.2f} s ({res.status}, {res.iterations} iterations; NRMSE {res.nrmse:.3g} "
          f"estimation, {res.nrmse_validation:.3g} validation; residual "
          f"{'white' if res.whiteness['white'] else 'NOT white'})")
    print(f"scipy least_squares (single shooting, finite differences): {t_ls:.2f} s ({ls.nfev} evaluations, "
          f"status {ls.status}: {ls.message})")
    print(f"ratio hysfuzz / least_squares: {t_hf / t_ls:.3g}")
    goal = t_hf < 30.0 and worst < 0.01
    print(f"goal (< 30 s, every estimate within 1 %): {'met' if goal else 'NOT met'} ({t_hf:.1f} s, worst "
          f"{worst:.2e})")


if __name__ == "__main__":
    main()
