"""Benchmark: example 1 with the IAFC over 20 s, hysfuzz against python-control and scipy on the same loop.

Run:  python benchmarks/closed_loop_example1.py [--repeats 10] [--baseline-repeats 1] [--budget 120]

All solvers integrate the same continuous closed loop with the simulator's defaults (actuator tau = 1e-3,
direction detector: play operator of half-width 0.1 on the uncompensated command relaxed with tau_s = tau,
boundary-layer sign sat((v - p) / width) with width = band), the same tolerances rtol = 1e-8, atol = 1e-10 and
the 1 ms output grid: hysfuzz's CasADi model, and a numpy transcription of it (``_baseline.py``) for the others.
The transcription is checked against hysfuzz's CasADi right-hand side at random states before anything is
timed. A comparison counts only when both MSEs agree to 3 significant digits. The sampled mode (1 kHz,
zero-order hold, RK4 plant) is a different discretisation: its MSE is compared between its compiled and VM
paths, and its target is absolute (< 10 ms a run). python-control's default solver (RK45, explicit) runs under
a wall budget; if it does not finish, its time is extrapolated from the simulated time it reached (a lower
bound on the ratio; no MSE).
"""

from __future__ import annotations

import argparse
import inspect
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _baseline as bl  # noqa: E402
from _machine import cpu_model  # noqa: E402

import hysfuzz as hf  # noqa: E402
import hysfuzz.simulation as S  # noqa: E402
from hysfuzz.simulation.continuous import _Continuous  # noqa: E402

# the simulator's defaults, read from its signature so the baselines cannot drift from them
_DEFAULTS = inspect.signature(hf.simulate).parameters
RTOL, ATOL, T_END, DT = _DEFAULTS["rtol"].default, _DEFAULTS["atol"].default, 20.0, 1e-3
TAU = _DEFAULTS["tau"].default
WIDTH = float(hf.examples.example1().controller("iafc").direction_width)
TAU_S = TAU if _DEFAULTS["tau_s"].default is None else _DEFAULTS["tau_s"].default


def check_baseline(sc, rhs, n: int = 200, seed: int = 1) -> float:
    """Largest relative difference between the numpy rhs and hysfuzz's CasADi rhs (``_Continuous.rhs``).

    States are drawn at random, with p placed within +-2 band of the uncompensated command v so that both
    sides of the clip and the boundary layer of the sign are exercised; raises if the difference exceeds 1e-12.
    """
    ctrl = sc.controller("iafc")
    settings = dict(dt=DT, tau=TAU, tau_s=TAU_S, rtol=RTOL, atol=ATOL, max_num_steps=200_000,
                    max_step=None, chunk=1.0)
    loop = _Continuous(sc, ctrl, settings)
    assert loop.nX == bl.N_STATES, (loop.nX, bl.N_STATES)
    v_of = casadi_v(sc, ctrl)
    rng = np.random.default_rng(seed)
    worst = 0.0
    band = float(ctrl.direction_band)
    for _ in range(n):
        X = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2), rng.uniform(-1, 2, 25),
                            rng.uniform(0.3, 2, 9), [0.0]])
        t = rng.uniform(0, 20)
        X[38] = float(v_of(X, t)) + rng.uniform(-2 * band, 2 * band)
        a = np.asarray(loop.rhs(X, t)).ravel()
        b = rhs(t, X)
        worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(a)))))
    if worst > 1e-12:
        raise SystemExit(f"the numpy baseline differs from hysfuzz's rhs by {worst:.3g} (relative): fix _baseline.py")
    return worst


def casadi_v(sc, ctrl):
    """hysfuzz's uncompensated command v(X, t), only to place p near v in :func:`check_baseline`."""
    import casadi as ca

    X, t = ca.SX.sym("X", bl.N_STATES), ca.SX.sym("t")
    r = sc.reference.function(2)(t)
    return ca.Function("v", [X, t], [ctrl.uncompensated(X[:2], X[4:38], r)])


def machine() -> str:
    model = cpu_model()
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (f"{model}, nproc = {os.cpu_count()}, Python {platform.python_version()}, "
            f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


CPU: dict[str, float] = {}  # median process CPU time of each timed call, by the row it goes to


def timed(fn, repeats: int, label: str | None = None):
    """Median wall time, all wall times, the last result; the median CPU time goes to CPU[label]."""
    ts, cs, out = [], [], None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    if label is not None:
        CPU[label] = float(np.median(cs))
    return float(np.median(ts)), ts, out


RESULT: dict[str, dict] = {}  # what docs/performance.md shows (filled by main)


class _OverBudget(Exception):
    pass


def main(argv: list[str] | None = None, rows_out: list | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10, help="runs of each hysfuzz mode (median reported)")
    ap.add_argument("--baseline-repeats", type=int, default=1, help="runs of each scipy/python-control solver")
    ap.add_argument("--budget", type=float, default=120.0, help="wall budget (s) of python-control's RK45")
    ap.add_argument("--skip-slow", action="store_true", help="hysfuzz only (no baselines)")
    ap.add_argument("--bdf-only", action="store_true", help="of the baselines, scipy BDF only")
    args = ap.parse_args(argv)

    import control as ct
    from scipy.integrate import solve_ivp

    print(f"machine: {machine()}")
    RESULT["machine"] = {"text": machine()}
    sc = hf.examples.example1()
    te = DT * np.arange(int(round(T_END / DT)) + 1)
    ctrl = sc.controller("iafc")
    rhs = bl.make_rhs(tau=TAU, width=float(ctrl.direction_width), tau_s=TAU_S, band=float(ctrl.direction_band))
    X0 = bl.initial_state()
    worst = check_baseline(sc, rhs)
    print(f"numpy baseline rhs vs hysfuzz's CasADi rhs at 200 random states: max relative difference {worst:.2e}")
    rows: list[tuple[str, float, float | None, str]] = []

    # -- hysfuzz
    t0 = time.perf_counter()
    kw = dict(mode="continuous", tau=TAU, tau_s=TAU_S, rtol=RTOL, atol=ATOL)
    r = hf.simulate(sc, **kw)
    cold_c = time.perf_counter() - t0
    med_c, ts_c, r = timed(lambda: hf.simulate(sc, **kw), args.repeats, "hysfuzz continuous (CVODES)")
    mse_c = r.mse()
    RESULT["hysfuzz continuous (CVODES)"] = {"wall": med_c, "mse": mse_c, "first": cold_c}
    rows.append(("hysfuzz continuous (CVODES)", med_c, mse_c,
                 f"min {min(ts_c):.3f} s, max {max(ts_c):.3f} s; first call {cold_c:.3f} s (builds)"))

    S.clear_cache()
    with S.use_compiled_loop(False):
        med_vm, _, rv = timed(lambda: hf.simulate(sc, mode="sampled"), max(3, args.repeats // 3))
    S.clear_cache()
    t0 = time.perf_counter()
    hf.simulate(sc, mode="sampled")
    cold_s = time.perf_counter() - t0
    med_s, _, rs = timed(lambda: hf.simulate(sc, mode="sampled"), max(args.repeats, 20))
    loop_ts, cpu_ts = [], []
    for _ in range(max(args.repeats, 20)):
        c0 = time.thread_time()
        loop_ts.append(hf.simulate(sc, mode="sampled").wall_s)
        cpu_ts.append(time.thread_time() - c0)
    med_loop = float(np.median(loop_ts))
    med_cpu = float(np.median(cpu_ts))
    RESULT["hysfuzz sampled"] = {"wall": med_s, "loop": med_loop, "mse": rs.mse()}
    rows.append(("hysfuzz sampled, compiled C (simulate() call)", med_s, rs.mse(),
                 f"loop alone {med_loop * 1e3:.2f} ms; CPU time of the call {med_cpu * 1e3:.2f} ms; "
                 f"first call {cold_s:.3f} s (build, load or compile)"))
    rows.append(("hysfuzz sampled, CasADi VM (simulate() call)", med_vm, rv.mse(), "use_compiled_loop(False)"))

    # -- baselines
    if not args.skip_slow:
        for method in ("BDF",) if args.bdf_only else ("BDF", "LSODA"):
            med, _, sol = timed(lambda m=method: solve_ivp(rhs, (0, T_END), X0, method=m, t_eval=te, rtol=RTOL,
                                                           atol=ATOL), args.baseline_repeats,
                                  f"scipy solve_ivp {method}, numpy rhs")
            ok = sol.status == 0
            rows.append((f"scipy solve_ivp {method}, numpy rhs", med, bl.mse(sol.t, sol.y[0]) if ok else None,
                         f"nfev {sol.nfev}" + ("" if ok else f", failed: {sol.message}")))

    if not args.skip_slow and not args.bdf_only:
        def upd(t, x, u, params):
            return rhs(t, x)

        sys_ = ct.nlsys(upd, None, states=bl.N_STATES, inputs=0, outputs=bl.N_STATES, name="example1_iafc")
        med, _, resp = timed(lambda: ct.input_output_response(
            sys_, T=te, X0=X0, solve_ivp_method="BDF", solve_ivp_kwargs={"rtol": RTOL, "atol": ATOL}),
            args.baseline_repeats, "python-control input_output_response, BDF")
        rows.append(("python-control input_output_response, BDF", med, bl.mse(resp.time, resp.states[0]), ""))

        reached = [0.0]
        start = [0.0]

        def upd_budget(t, x, u, params):
            if time.perf_counter() - start[0] > args.budget:
                raise _OverBudget
            reached[0] = max(reached[0], t)
            return rhs(t, x)

        sys_b = ct.nlsys(upd_budget, None, states=bl.N_STATES, inputs=0, outputs=bl.N_STATES, name="example1_iafc_rk45")
        start[0] = time.perf_counter()
        try:
            resp = ct.input_output_response(sys_b, T=te, X0=X0, solve_ivp_kwargs={"rtol": RTOL, "atol": ATOL})
            wall = time.perf_counter() - start[0]
            rows.append(("python-control input_output_response, default (RK45)", wall,
                         bl.mse(resp.time, resp.states[0]), ""))
        except _OverBudget:
            est = args.budget * T_END / max(reached[0], 1e-12)
            rows.append(("python-control input_output_response, default (RK45)", est, None,
                         f"over the {args.budget:g} s budget at t = {reached[0]:.4g} s of 20 s; "
                         f"time extrapolated (a lower bound), no MSE"))

    # -- report
    print(f"\nexample 1, IAFC, T = {T_END:g} s, rtol = {RTOL:g}, atol = {ATOL:g}, tau = {TAU:g}, "
          f"tau_s = {TAU_S:g}, band = width = {WIDTH:g}; medians of {args.repeats} (hysfuzz) / "
          f"{args.baseline_repeats} (baselines) runs\n")
    print(f"{'solver':52s} {'wall (s)':>10s} {'CPU (s)':>10s} {'MSE':>12s} {'vs hysfuzz cont.':>17s}  notes")
    cpu_c = CPU["hysfuzz continuous (CVODES)"]
    for name, wall, mse, note in rows:
        ratio = wall / med_c
        ms = f"{mse:.6e}" if mse is not None else "-"
        c = f"{CPU[name]:10.4g}" if name in CPU else f"{'-':>10s}"
        rc = f" (CPU {CPU[name] / cpu_c:.1f}x)" if name in CPU else ""
        print(f"{name:52s} {wall:10.4g} {c} {ms:>12s} {ratio:16.1f}x{rc}  {note}")

    def agree(a, b):
        return a is not None and b is not None and f"{a:.2e}" == f"{b:.2e}"

    print("\nchecks:")
    print(f"  compiled and VM sampled MSE agree to 3 digits: {agree(rs.mse(), rv.mse())} "
          f"({rs.mse():.6e} vs {rv.mse():.6e})")
    by = {name: (wall, mse) for name, wall, mse, _ in rows}
    for name, target in (("scipy solve_ivp BDF, numpy rhs", 40.0),
                         ("python-control input_output_response, default (RK45)", 100.0)):
        if name in by:
            wall, mse = by[name]
            valid = agree(mse, mse_c) or mse is None
            # on a shared machine the load changes between the timed calls: CPU time is the comparison
            ratio = CPU[name] / cpu_c if name in CPU else wall / med_c
            RESULT[name] = {"wall": wall, "cpu": CPU.get(name), "mse": mse, "ratio": ratio}
            print(f"  {name}: {ratio:.1f}x the CPU time of hysfuzz continuous (wall {wall / med_c:.1f}x; target "
                  f">= {target:g}x): {'met' if ratio >= target else 'NOT met'}"
                  + ("" if mse is None else f"; MSEs agree: {agree(mse, mse_c)}")
                  + ("" if valid else " (comparison void)"))
    for name in ("scipy solve_ivp LSODA, numpy rhs", "python-control input_output_response, BDF"):
        if name in by and by[name][1] is not None:
            print(f"  {name}: MSEs agree with hysfuzz continuous: {agree(by[name][1], mse_c)}")
    print(f"  sampled mode, 20 s at 1 kHz: loop {med_loop * 1e3:.2f} ms, simulate() {med_s * 1e3:.2f} ms "
          f"CPU {med_cpu * 1e3:.2f} ms (target < 10 ms): "
          f"{'met' if med_s < 0.010 else ('loop met' if med_loop < 0.010 else 'NOT met')}")
    if rows_out is not None:
        rows_out.extend(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
