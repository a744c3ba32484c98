"""Benchmark: a 2000-run sampled sweep of example 1 against its scalar limit, one run at a time and batched.

Run:  python benchmarks/sweep_example1.py [--runs 2000]

On a machine shared with other jobs the sweep's processes get less than their cores; the CPU ratio (the
sweep's CPU time, its worker processes included, over runs x one run's CPU time) is printed beside the wall
ratio as what the wall ratio would be on idle cores.

The runs draw the plant parameter a uniformly in [0.5, 1.5] and the seed of theta(0) (``example1(seed, a)``),
20 s at 1 kHz each. The scalar limit is ``runs x (one run's time) / cores``, one run's time being the median
wall time of ``hysfuzz.simulate(example1(), mode="sampled")`` on one core (the compiled loop), measured just
before and just after each sweep: the faster of the two medians is used, so a slowdown of the machine while one
of them is timed cannot make the limit generous (both are printed). The sweep runs on the default local path
(one process per core) twice: with ``use_batched_loop(False)`` (the compiled scalar loop, one run at a time;
target within 1.1x of the limit) and batched (B runs per compiled loop, :mod:`hysfuzz.simulation.batched`;
target <= 0.5x of the limit). Their MSEs are compared run by run.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from closed_loop_example1 import machine  # noqa: E402

import hysfuzz as hf  # noqa: E402
from hysfuzz.simulation.batched import LANES, flags, use_batched_loop  # noqa: E402
from hysfuzz.sweeps import integers, sweep, uniform  # noqa: E402

PARAMS = {"plant.a": uniform(0.5, 1.5), "seed": integers(0, 10_000)}
#: a value of a inside the sweep's range, for the context line (one run at a != 1)
A_TYPICAL = 0.8


def one_run(repeats: int = 30, a: float = 1.0) -> tuple[float, float]:
    """Median wall and CPU time (s) of one sampled simulate() call of example 1 (built and compiled beforehand).

    ``a`` = 1 (the default) is the limit's run; CasADi folds the product ``a * ...`` away when a = 1, so a run
    at another a (the sweep's draws) costs a few per cent more: :func:`measure` reports one at ``A_TYPICAL``.
    """
    sc = hf.examples.example1(a=a)
    hf.simulate(sc, mode="sampled")
    ts, cs = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        hf.simulate(sc, mode="sampled")
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    return float(np.median(ts)), float(np.median(cs))


def setup_time(runs: int = 200, batches: int = 3) -> float:
    """CPU time (s) a run's set-up takes on the unbatched path (its numeric build through the construction path,
    the loop's inputs and initial state, its resolved parameter JSON), fastest of ``batches`` passes over ``runs``
    draws of the sweep's distribution: the per-run work beside the compiled loop."""
    from hysfuzz.sweeps import params as SP
    from hysfuzz.sweeps import runner as SR

    spec = SR._Spec(source="example1", controller="iafc", mode="sampled", sim={}, after=1.0, threads=1,
                    trajectories=False, batched=False)
    rng = np.random.default_rng(0)
    draws = [{"plant.a": float(rng.uniform(0.5, 1.5)), "seed": int(rng.integers(0, 10_000))} for _ in range(runs)]
    best = float("inf")
    for _ in range(batches):
        c0 = time.process_time()
        for p in draws:
            s = SP.setup("example1", "iafc", p)
            SR._fast_setup(spec, s)
            SR._resolved(spec, s)
        best = min(best, (time.process_time() - c0) / runs)
    return best


def cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _one_sweep(runs: int, flag: bool | None, ncpu: int) -> tuple[dict, object]:
    """One timed sweep between two timings of the limit's run: its figures and its table."""
    before = one_run()
    with use_batched_loop(flag):
        c0, t0 = cpu(), time.perf_counter()
        res = sweep("example1", PARAMS, runs=runs, progress=False)
        wall, used = time.perf_counter() - t0, cpu() - c0
    after = one_run()
    # the faster of the two: a slowdown of the machine while one run is timed cannot make the limit generous
    t1, c1 = min(before[0], after[0]), min(before[1], after[1])
    limit = runs * t1 / ncpu
    tab = res.table
    # on a shared machine the sweep's processes get less than their cores: the CPU ratio (the sweep's CPU
    # time over runs x one run's CPU time) is what the wall ratio would be on idle cores
    return ({"one_run": t1, "one_run_cpu": c1, "one_run_before_after": (before[0], after[0]),
             "limit": limit, "wall": wall, "cpu": used, "ratio": wall / limit, "cpu_ratio": used / (runs * c1),
             "ok": int((tab.status == "ok").sum()), "mse_median": float(tab.mse.median())}, tab)


def measure(runs: int, repeats: int = 3) -> dict:
    """Both sweeps and their limits, each timed ``repeats`` times; the numbers docs/performance.md shows.

    A sweep's time on this shared machine moves by several per cent from one repetition to the next (its
    processes share the host with other machines' work): the figures reported for each path are those of the
    repetition with the median wall ratio, and every repetition's wall and CPU ratios are kept (``ratios``).
    """
    ncpu = os.cpu_count() or 1
    sweep("example1", PARAMS, runs=2 * LANES, progress=False)  # classify, build or load the loops once
    out: dict = {"runs": runs, "cores": ncpu, "lanes": LANES, "flags": " ".join(flags()), "repeats": repeats}
    tables = {}
    for label, flag in (("unbatched", False), ("batched", None)):
        reps = [_one_sweep(runs, flag, ncpu) for _ in range(repeats)]
        order = sorted(range(repeats), key=lambda i: reps[i][0]["ratio"])
        fig, tables[label] = reps[order[(repeats - 1) // 2]]
        fig["ratios"] = [(r["ratio"], r["cpu_ratio"]) for r, _ in reps]
        out[label] = fig
    out["one_run_typical_a"] = one_run(a=A_TYPICAL)  # context only: the targets use the run at a = 1
    out["setup_cpu"] = setup_time()
    ta, tb = tables["unbatched"], tables["batched"]
    both = ((ta.status == "ok") & (tb.status == "ok")).to_numpy()
    out["same_status"] = bool((ta.status.to_numpy() == tb.status.to_numpy()).all())
    out["failed_runs"] = [int(r) for r in ta.run[ta.status != "ok"]]
    out["failed_errors"] = sorted(set(ta.error[ta.status != "ok"]))[:3]
    a, b = ta.mse.to_numpy()[both], tb.mse.to_numpy()[both]
    rel = np.abs(a - b) / np.abs(a)
    out["mse_max_rel"] = float(np.max(rel))
    # runs whose trajectory amplifies rounding (the last bits of libmvec's exp against libm's): docs/limits.md
    out["n_differ"] = int(np.sum(rel > 1e-10))
    out["mse_max_rel_rest"] = float(np.max(rel[rel <= 1e-10])) if np.any(rel <= 1e-10) else float("nan")
    out["maxrss_mb"] = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                           resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    return out


def report(m: dict) -> str:
    lines = []
    for label, target, rule in (("unbatched", 1.1, "<="), ("batched", 0.5, "<=")):
        r = m[label]
        lines.append(f"{label}: {m['runs']} runs in {r['wall']:.2f} s wall (CPU {r['cpu']:.2f} s), {r['ok']} ok; "
                     f"one run {r['one_run'] * 1e3:.2f} ms -> limit {r['limit']:.2f} s on {m['cores']} cores; "
                     f"ratio {r['ratio']:.2f} (target {rule} {target}; the median of {len(r['ratios'])} "
                     f"repetitions: wall {', '.join(f'{w:.2f}' for w, _ in r['ratios'])}, CPU "
                     f"{', '.join(f'{c:.2f}' for _, c in r['ratios'])}): "
                     f"{'met' if r['ratio'] <= target else 'NOT met'}; CPU ratio {r['cpu_ratio']:.2f} "
                     f"(one run {r['one_run_cpu'] * 1e3:.2f} ms CPU; wall before / after the sweep "
                     f"{r['one_run_before_after'][0] * 1e3:.2f} / {r['one_run_before_after'][1] * 1e3:.2f} ms): "
                     f"{'met' if r['cpu_ratio'] <= target else 'NOT met'}")
    ta, ca_ = m["one_run_typical_a"]
    lines.append(f"context: one run at a = {A_TYPICAL:g} takes {ta * 1e3:.2f} ms ({ca_ * 1e3:.2f} ms CPU), "
                 f"{ca_ / m['unbatched']['one_run_cpu']:.3f} x the limit's run at a = 1 (CPU); a run's set-up "
                 f"{m['setup_cpu'] * 1e3:.2f} ms CPU ({m['setup_cpu'] / m['unbatched']['one_run_cpu']:.1%} of the "
                 "limit's run)")
    lines.append(f"MSE median {m['batched']['mse_median']:.6e}; batched vs unbatched MSEs (runs ok in both): "
                 f"largest relative difference {m['mse_max_rel']:.1e} ({m['n_differ']} runs above 1e-10, the others "
                 f"within {m['mse_max_rel_rest']:.1e}); same status in both: {m['same_status']}; "
                 f"failed runs {m['failed_runs']} {m['failed_errors']}; peak RSS of a process {m['maxrss_mb']:.0f} MB")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3, help="timed sweeps per path (the median is reported)")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    print(report(measure(args.runs, args.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
