"""Batched closed-loop runs: grids or random draws of parameters, on all local cores or any Executor.

``sweep(scenario, parameters)`` runs one simulation per variant and returns a table of metrics per run.

How a parameter name maps onto a run
------------------------------------
* ``x0[i]``, ``z0[i]`` (or ``x0``, ``z0`` for a whole vector), ``u0``, ``omega0``: the initial plant state,
  controller state (adaptive parameters) and hysteresis input / output of the run.
* ``<controller>.<attr>`` (e.g. ``iafc.gamma1``): a design parameter of the swept controller, applied with
  :meth:`hysfuzz.Controller.replace`.
* anything else (``seed``, ``a``, or ``plant.a``: the prefix ``plant.`` is dropped) is a keyword of the scenario
  builder: ``example1(seed=..., a=...)`` when ``scenario`` is an example name, or an entry of the dict passed to
  your own ``build(params) -> Scenario`` callable.

The fast path
-------------
In the sampled mode with a C compiler available, runs share one compiled loop (:mod:`hysfuzz._compiled`) and
only metrics come back (no trajectory is stored). Builder keywords and controller attributes that the builder
accepts as CasADi symbols (``example1``'s ``a``; the IAFC's ``gamma1``, ``gamma2``, ``c``, ``d``, ``beta``)
become inputs of that one loop; others (e.g. the gains ``k``) give one compiled loop per distinct value.
Runs execute on a thread pool (the compiled loop releases the GIL). A run whose metrics show a failure (a
non-finite state, a state above ``state_bound``, or the controller's failure rule on the running min/max of its
diagnostics) is run again with :func:`hysfuzz.simulate` to record its error. Continuous-mode sweeps and
``trajectories=True`` call :func:`hysfuzz.simulate` per run.

Metrics per run: ``mse`` (34) over the whole grid, ``mse_after`` (t >= ``after``), ``max_abs_e``,
``max_abs_u``; ``status`` ("ok" or "failed") and ``error``.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import inspect
import io
import itertools
import json
import math
import os
import pickle
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from . import examples
from .controllers.base import Controller
from .errors import HysfuzzError, OutputExistsError, ParameterError
from .scenario import Scenario
from .simulate import MODES, SimulationResult, _Sampled, simulate

__all__ = ["sweep", "SweepResult", "Distribution", "uniform", "loguniform", "normal", "integers", "choice",
           "METRICS"]

METRICS = ("mse", "mse_after", "max_abs_e", "max_abs_u")
#: controller attributes that may be CasADi symbols in the compiled fast path (read directly by the laws)
SYMBOLIC_CONTROLLER_ATTRS = ("gamma1", "gamma2", "c", "d", "beta")
_RUNTIME = re.compile(r"^(x0|z0)(\[(\d+)\])?$|^(u0|omega0)$")
_ROW_FIXED = ("run",)
#: local sweeps of at least this many runs use one process per core (measured faster than threads, see
#: docs/performance.md); smaller ones, unpicklable builders and ``workers=`` use threads in this process
_PROCESS_MIN_RUNS = 200
_ROW_TAIL = ("status", "error", *METRICS, "wall_s")


# ---------------------------------------------------------------------------------------------- draws
@dataclasses.dataclass(frozen=True)
class Distribution:
    """A random draw for a parameter: ``kind`` one of uniform, loguniform, normal, integers, choice."""

    kind: str
    args: tuple

    def draw(self, rng: np.random.Generator) -> Any:
        """One value from ``rng``."""
        if self.kind == "uniform":
            return float(rng.uniform(*self.args))
        if self.kind == "loguniform":
            lo, hi = self.args
            return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
        if self.kind == "normal":
            return float(rng.normal(*self.args))
        if self.kind == "integers":
            return int(rng.integers(*self.args))
        if self.kind == "choice":
            vals = self.args[0]
            return vals[int(rng.integers(len(vals)))]
        raise ParameterError(f"unknown distribution {self.kind!r}")


def uniform(low: float, high: float) -> Distribution:
    """Uniform in [low, high)."""
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ParameterError(f"uniform needs finite low < high (got {low!r}, {high!r})")
    return Distribution("uniform", (float(low), float(high)))


def loguniform(low: float, high: float) -> Distribution:
    """Log-uniform in [low, high), 0 < low < high."""
    if not (np.isfinite(high) and 0 < low < high):
        raise ParameterError(f"loguniform needs 0 < low < high (got {low!r}, {high!r})")
    return Distribution("loguniform", (float(low), float(high)))


def normal(mean: float, std: float) -> Distribution:
    """Normal with the given mean and standard deviation (> 0)."""
    if not (np.isfinite(mean) and np.isfinite(std) and std > 0):
        raise ParameterError(f"normal needs a finite mean and std > 0 (got {mean!r}, {std!r})")
    return Distribution("normal", (float(mean), float(std)))


def integers(low: int, high: int) -> Distribution:
    """Integers in [low, high) (e.g. seeds)."""
    if int(low) >= int(high):
        raise ParameterError(f"integers needs low < high (got {low!r}, {high!r})")
    return Distribution("integers", (int(low), int(high)))


def choice(values: Sequence[Any]) -> Distribution:
    """One of ``values``, equally likely."""
    if len(values) == 0:
        raise ParameterError("choice needs at least one value")
    return Distribution("choice", (tuple(values),))


def _plan(parameters: Any, runs: int | None, seed: int) -> list[dict[str, Any]]:
    """The list of runs (parameter dicts) from a grid, random draws or an explicit list."""
    if isinstance(parameters, Mapping):
        if not parameters:
            raise ParameterError("parameters must name at least one parameter")
        rand = {k: v for k, v in parameters.items() if isinstance(v, Distribution) or callable(v)}
        if rand:
            if runs is None or not isinstance(runs, int) or runs < 1:
                raise ParameterError(f"random draws need runs = a positive integer (got runs={runs!r})")
            rng = np.random.default_rng(seed)
            out = []
            for _ in range(runs):
                row = {}
                for k, v in parameters.items():
                    if isinstance(v, Distribution):
                        row[k] = v.draw(rng)
                    elif callable(v):
                        row[k] = v(rng)
                    else:
                        row[k] = v
                out.append(row)
            return out
        names = list(parameters)
        values = []
        for k in names:
            v = parameters[k]
            if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
                v = [v]
            v = list(v)
            if not v:
                raise ParameterError(f"parameters[{k!r}] must list at least one value")
            values.append(v)
        out = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]
        if runs is not None and runs != len(out):
            raise ParameterError(f"runs={runs} does not match the grid's {len(out)} runs (leave runs unset)")
        return out
    if isinstance(parameters, Sequence) and parameters and all(isinstance(p, Mapping) for p in parameters):
        return [dict(p) for p in parameters]
    raise ParameterError(
        "parameters must be a dict of name -> values (grid) or -> Distribution (random, with runs=N), "
        f"or a list of dicts (got {type(parameters).__name__})"
    )


# ------------------------------------------------------------------------------------------ the spec
@dataclasses.dataclass
class _Spec:
    """Everything a worker needs to run a chunk (picklable when ``source`` is an example name or a function)."""

    source: Any  # example name, Scenario, or build(params) -> Scenario
    controller: str
    mode: str
    sim: dict[str, Any]
    after: float
    threads: int
    trajectories: bool


def _split_params(params: Mapping[str, Any], ctrl_name: str) -> tuple[dict, dict, dict]:
    """(runtime, controller attrs, builder keywords) of one run's parameters."""
    runtime, cattrs, build = {}, {}, {}
    for k, v in params.items():
        if _RUNTIME.match(k):
            runtime[k] = v
        elif k.startswith(ctrl_name + "."):
            cattrs[k[len(ctrl_name) + 1 :]] = v
        elif k.startswith("plant."):
            build[k[len("plant.") :]] = v
        else:
            build[k] = v
    return runtime, cattrs, build


def _build(spec: _Spec, build_kw: Mapping[str, Any]) -> Scenario:
    src = spec.source
    if isinstance(src, str):
        return examples.get(src, **build_kw)
    if isinstance(src, Scenario):
        if build_kw:
            raise ParameterError(
                f"a fixed Scenario takes only x0[i], z0[i], u0, omega0 and {spec.controller}.<attr> parameters "
                f"(got {sorted(build_kw)}); pass an example name or a build(params) -> Scenario callable"
            )
        return src
    sc = src(dict(build_kw))
    if not isinstance(sc, Scenario):
        raise ParameterError(f"build(params) must return a Scenario (got {type(sc).__name__})")
    return sc


def _controller(sc: Scenario, name: str, attrs: Mapping[str, Any]) -> Controller:
    ctrl = sc.controller(name)
    return ctrl.replace(**attrs) if attrs else ctrl


def _initial(sc: Scenario, ctrl: Controller, runtime: Mapping[str, Any]) -> np.ndarray:
    x0 = np.array(sc.x0, dtype=float)
    z0 = np.array(ctrl.initial_state(), dtype=float)
    u0, omega0 = sc.u0, sc.omega0
    for k, v in runtime.items():
        m = _RUNTIME.match(k)
        if m.group(4) == "u0":
            u0 = float(v)
        elif m.group(4) == "omega0":
            omega0 = float(v)
        else:
            vec = x0 if m.group(1) == "x0" else z0
            if m.group(3) is None:
                vec[:] = np.asarray(v, dtype=float)
            else:
                i = int(m.group(3))
                if i >= vec.size:
                    raise ParameterError(f"{k}: index {i} out of range (the vector has {vec.size} entries)")
                vec[i] = float(v)
    x0 = sc.plant.check_state(x0, "x0")
    z0 = ctrl.check_state(z0, "z0")
    return np.concatenate([x0, sc.plant.hysteresis.initial_state(u0, omega0), [u0], z0])


def _runtime_kwargs(runtime: Mapping[str, Any], sc: Scenario, ctrl: Controller) -> dict[str, Any]:
    X0 = _initial(sc, ctrl, runtime)
    n, nh = sc.plant.n, sc.plant.hysteresis.n_states
    kw: dict[str, Any] = {"x0": X0[:n], "z0": X0[n + nh + 1 :]}
    return kw


# -------------------------------------------------------------------------- the compiled fast path
def _symbolic_controller(ctrl: Controller, attrs: Mapping[str, ca.SX]) -> Controller:
    c = copy.copy(ctrl)
    for nm in ("law_function", "rate_function", "diagnostics_function"):
        c.__dict__.pop(nm, None)
    for k, v in attrs.items():
        setattr(c, k, v)
    return c


class _Template:
    """One compiled parametric loop: the sampled closed loop with the symbolic parameters as inputs."""

    def __init__(self, spec: _Spec, sym_build: list[str], sym_ctrl: list[str], fixed_build: dict,
                 fixed_ctrl: dict) -> None:
        syms = {k: ca.SX.sym(k.replace(".", "_")) for k in [*sym_build, *sym_ctrl]}
        sc = _build(spec, {**fixed_build, **{k: syms[k] for k in sym_build}})
        ctrl = _controller(sc, spec.controller, fixed_ctrl)
        if sym_ctrl:
            ctrl = _symbolic_controller(ctrl, {k: syms[k] for k in sym_ctrl})
        if sym_build:
            sc.plant.allow_free_symbols()
        self.names = [*sym_build, *sym_ctrl]
        p = ca.vertcat(*[syms[k] for k in self.names]) if self.names else None
        settings = {"dt": spec.sim.get("dt", 1e-3), "substeps": spec.sim.get("substeps", 4)}
        self.runner = _Sampled(sc, ctrl, settings, params=p)
        loop = self.runner.compiled()
        if loop is None:
            raise _NoFastPath("no C compiler (or compilation failed)")
        self.loop = loop


class _NoFastPath(Exception):
    pass


_TEMPLATES: dict[tuple, _Template | None] = {}


def _perturbed(v: Any) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return not v
    if isinstance(v, (int, np.integer)):
        return int(v) + 1
    if isinstance(v, (float, np.floating)):
        return float(v) * 1.5 + 0.125
    raise TypeError(type(v).__name__)


def _io_source(spec: _Spec, build_kw: dict, cattrs: dict) -> str:
    sc = _build(spec, build_kw)
    ctrl = _controller(sc, spec.controller, cattrs)
    settings = {"dt": spec.sim.get("dt", 1e-3), "substeps": spec.sim.get("substeps", 4)}
    return _Sampled(sc, ctrl, settings).io.serialize()


def _classify(spec: _Spec, build_kw: dict, cattrs: dict) -> tuple[list[str], list[str], list[str]]:
    """Sort a run's builder keywords and controller attributes, once per sweep (by trial builds).

    Returns (symbolic builder keywords, symbolic controller attributes, initial-state-only keywords): the first
    two become inputs of the compiled loop; the third (e.g. ``seed``, which draws theta(0)) leave the loop
    unchanged, as a build with another value shows; every other name gives one compiled loop per value.
    """
    sym_ctrl = [k for k in cattrs if k in SYMBOLIC_CONTROLLER_ATTRS and isinstance(cattrs[k], (int, float))
                and not isinstance(cattrs[k], bool)]
    sym_build, initial_only = [], []
    base_src = None
    for k, v in build_kw.items():
        if not isinstance(v, (bool, np.bool_)) and isinstance(v, (float, int, np.floating, np.integer)) \
                and not isinstance(v, (int, np.integer)):
            try:
                _build(spec, {**build_kw, k: ca.SX.sym(k)})
                sym_build.append(k)
                continue
            except Exception:  # the builder cannot take a symbol for k
                pass
        try:
            if base_src is None:
                base_src = _io_source(spec, build_kw, cattrs)
            if _io_source(spec, {**build_kw, k: _perturbed(v)}, cattrs) == base_src:
                initial_only.append(k)
        except Exception:  # cannot tell: one loop per value
            continue
    return sym_build, sym_ctrl, initial_only


def _template_for(spec: _Spec, build_kw: dict, cattrs: dict) -> tuple[_Template, list[float]] | None:
    src_key = spec.source if isinstance(spec.source, str) else id(spec.source)
    key0 = (src_key, spec.controller, tuple(build_kw), tuple(cattrs), spec.sim.get("dt", 1e-3),
            spec.sim.get("substeps", 4))
    names = _TEMPLATES.get(("names", *key0))
    if names is None:
        names = _classify(spec, build_kw, cattrs)
        _TEMPLATES[("names", *key0)] = names
    sym_build, sym_ctrl, initial_only = names
    fixed_build = {k: v for k, v in build_kw.items() if k not in sym_build}
    fixed_ctrl = {k: v for k, v in cattrs.items() if k not in sym_ctrl}
    struct_build = {k: v for k, v in fixed_build.items() if k not in initial_only}
    key = (*key0, json.dumps(struct_build, sort_keys=True, default=repr),
           json.dumps(fixed_ctrl, sort_keys=True, default=repr))
    if key not in _TEMPLATES:
        try:
            _TEMPLATES[key] = _Template(spec, sym_build, sym_ctrl, fixed_build, fixed_ctrl)
        except Exception:  # no compiler, or a symbol reached a part that needs numbers: per-run simulate()
            _TEMPLATES[key] = None
    tpl = _TEMPLATES[key]
    if tpl is None:
        return None
    values = [float(build_kw[k]) if k in build_kw else float(cattrs[k]) for k in tpl.names]
    return tpl, values


def _metrics_from_result(res: SimulationResult, after: float) -> dict[str, float]:
    e = res.e
    return {
        "mse": res.mse(), "mse_after": res.mse(after=after) if res.t[-1] >= after else float("nan"),
        "max_abs_e": float(np.max(np.abs(e))), "max_abs_u": float(np.max(np.abs(res.u_cmd))),
    }


def _slow_run(spec: _Spec, params: Mapping[str, Any]) -> tuple[dict[str, Any], SimulationResult | None]:
    runtime, cattrs, build_kw = _split_params(params, spec.controller)
    sc = _build(spec, build_kw)
    ctrl = _controller(sc, spec.controller, cattrs)
    kw = _runtime_kwargs(runtime, sc, ctrl)
    if "u0" in runtime or "omega0" in runtime:
        sc = sc.replace(u0=float(runtime.get("u0", sc.u0)), omega0=float(runtime.get("omega0", sc.omega0)))
    res = simulate(sc, ctrl, mode=spec.mode, **kw, **spec.sim)
    return _metrics_from_result(res, spec.after), res


def _fast_run(spec: _Spec, params: Mapping[str, Any]) -> dict[str, Any] | None:
    """Metrics of one run by the compiled loop, or None when the fast path does not apply."""
    runtime, cattrs, build_kw = _split_params(params, spec.controller)
    got = _template_for(spec, build_kw, cattrs)
    if got is None:
        return None
    tpl, pvals = got
    # the numeric build gives the initial states (cheap; the loop itself is shared)
    sc = _build(spec, build_kw)
    ctrl = _controller(sc, spec.controller, cattrs)
    X0 = _initial(sc, ctrl, runtime)
    nxh = sc.plant.n + sc.plant.hysteresis.n_states
    X0 = np.concatenate([X0, ctrl.initial_memory(X0[nxh])])  # the sampled loop's direction memory
    T = spec.sim.get("T") or sc.T
    dt = spec.sim.get("dt", 1e-3)
    N = int(round(T / dt))
    t = dt * np.arange(N + 1)
    _, _, acc = tpl.loop.run(X0, t, np.array(pvals), store=False, t_after=spec.after)
    bound = spec.sim.get("state_bound", 1e8)
    ny = tpl.loop.ny
    lo, hi = acc[7::2][:ny], acc[8::2][:ny]
    n = sc.plant.n
    dnames = tpl.runner.diagnostic_names
    diag = {nm: np.array([lo[4 + n + j], hi[4 + n + j]]) for j, nm in enumerate(dnames)}
    flagged = ctrl.failure(diag)
    if acc[6] >= 0 or not acc[5] <= bound or (flagged is not None and np.any(flagged[0])):
        raise _Rerun()
    return {"mse": acc[0] / (N + 1), "mse_after": acc[1] / acc[2] if acc[2] > 0 else float("nan"),
            "max_abs_e": float(acc[3]), "max_abs_u": float(acc[4])}


class _Rerun(Exception):
    pass


def _one(spec: _Spec, idx: int, params: Mapping[str, Any]) -> tuple[dict[str, Any], SimulationResult | None]:
    t0 = time.perf_counter()
    row: dict[str, Any] = {"run": idx, **params, "status": "ok", "error": ""}
    res = None
    try:
        m = None
        if spec.mode == "sampled" and not spec.trajectories:
            try:
                m = _fast_run(spec, params)
            except _Rerun:
                m = None
        if m is None:
            m, res = _slow_run(spec, params)
        row.update(m)
    except (HysfuzzError, RuntimeError, ValueError, TypeError, ArithmeticError) as exc:
        row.update({k: float("nan") for k in METRICS})
        row["status"] = "failed"
        row["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
    row["wall_s"] = time.perf_counter() - t0
    return row, (res if spec.trajectories else None)


def _run_chunk(spec: _Spec, chunk: list[tuple[int, dict]]) -> list[tuple[dict[str, Any], Any]]:
    """Run a chunk of (index, params): the unit of work sent to an executor (module-level, picklable)."""
    if spec.threads > 1 and len(chunk) > 1:
        if spec.mode == "sampled" and not spec.trajectories:  # build the shared loop once, before the threads
            _one(spec, *chunk[0])
        with ThreadPoolExecutor(spec.threads) as pool:
            return list(pool.map(lambda c: _one(spec, *c), chunk))
    return [_one(spec, *c) for c in chunk]


# -------------------------------------------------------------------------------------------- output file
def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    if isinstance(v, (list, tuple, np.ndarray)):
        return json.dumps(np.asarray(v, dtype=float).tolist())
    return str(v)


def _same(a: str, b: Any) -> bool:
    s = _fmt(b)
    if a == s:
        return True
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    except (TypeError, ValueError):
        return False


def _read_done(path: Path, columns: list[str], plan: list[dict]) -> dict[int, dict[str, str]]:
    """Rows already in ``path`` (resume); repairs a partial last line left by an interruption."""
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):
        cut = raw.rfind(b"\n") + 1
        with open(path, "r+b") as fh:
            fh.truncate(cut)
        raw = raw[:cut]
    if not raw:
        return {}
    reader = csv.reader(io.StringIO(raw.decode()))
    header = next(reader)
    if header != columns:
        raise ParameterError(
            f"{path} was written by a different sweep (columns {header}, expected {columns}); "
            "use another file or force=True to overwrite it"
        )
    done: dict[int, dict[str, str]] = {}
    for rec in reader:
        if len(rec) != len(columns):
            continue
        row = dict(zip(columns, rec, strict=True))
        i = int(row["run"])
        if i >= len(plan) or not all(_same(row[k], v) for k, v in plan[i].items()):
            raise ParameterError(
                f"{path}: run {i} has other parameter values than this sweep's; "
                "use another file or force=True to overwrite it"
            )
        done[i] = row
    return done


# ------------------------------------------------------------------------------------------------ result
@dataclasses.dataclass
class SweepResult:
    """What :func:`sweep` returns.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per run, sorted by ``run``: the parameters, ``status``, ``error``, the metrics and ``wall_s``.
    trajectories : dict of int to SimulationResult
        With ``trajectories=True``, each successful run's result by run index (else empty).
    path : Path or None
        The output file.
    wall_s : float
        Wall time of the sweep (s).
    """

    table: Any
    trajectories: dict[int, SimulationResult]
    path: Path | None
    wall_s: float
    parameters: list[str]

    @property
    def failed(self) -> Any:
        """The failed runs (rows of :attr:`table`)."""
        return self.table[self.table["status"] != "ok"]


def _table(rows: list[dict[str, Any]], columns: list[str]):
    import pandas as pd

    df = pd.DataFrame(rows, columns=columns)
    for k in ("run",):
        df[k] = df[k].astype(int)
    for k in (*METRICS, "wall_s"):
        df[k] = pd.to_numeric(df[k], errors="coerce")
    df["error"] = df["error"].fillna("").astype(str)
    for k in columns:
        if k in ("run", "status", "error", *METRICS, "wall_s"):
            continue
        conv = pd.to_numeric(df[k], errors="coerce")
        if not conv.isna().any():
            df[k] = conv
    return df.sort_values("run").reset_index(drop=True)


def sweep(
    scenario: str | Scenario | Callable[[dict[str, Any]], Scenario],
    parameters: Mapping[str, Any] | Sequence[Mapping[str, Any]],
    *,
    runs: int | None = None,
    seed: int = 0,
    controller: str = "iafc",
    mode: str = "sampled",
    after: float = 1.0,
    trajectories: bool = False,
    out: str | os.PathLike | None = None,
    resume: bool = True,
    force: bool = False,
    executor: Executor | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: bool = True,
    processes: bool = True,
    **simulate_kwargs: Any,
) -> SweepResult:
    """Run many variants of a closed loop and tabulate their metrics.

    Parameters
    ----------
    scenario : str, Scenario or callable
        An example name (``"example1"``), a fixed Scenario (only initial states and controller attributes can
        vary), or ``build(params) -> Scenario`` receiving the builder parameters of a run (module docstring).
        With a process-based executor the callable must be picklable (a module-level function; Dask uses
        cloudpickle, which also takes lambdas).
    parameters : dict or list of dict
        ``{name: values}``: the grid of all combinations; ``{name: Distribution}`` (:func:`uniform`,
        :func:`normal`, :func:`integers`, ...; constants allowed): ``runs`` random draws from
        ``numpy.random.default_rng(seed)``; or an explicit list of ``{name: value}``. Names: module docstring.
    runs : int, optional
        Number of random draws (random parameters only).
    seed : int
        Seed of the random draws.
    controller : str
        The controller of the scenario to run.
    mode : {"sampled", "continuous"}
        Simulation mode (the sampled mode has the compiled fast path).
    after : float
        ``mse_after`` is the MSE over t >= after (s).
    trajectories : bool
        Keep each run's :class:`~hysfuzz.SimulationResult` (slower: every run goes through ``simulate``).
    out : path, optional
        CSV file the rows are appended to as runs finish (one write and flush per chunk); with ``resume`` an
        interrupted sweep continues where it stopped, skipping runs already in the file.
    resume : bool
        Continue an existing ``out`` file of the same sweep (default). False: an existing file is an error
        unless ``force``.
    force : bool
        Overwrite an existing ``out`` file (starts afresh).
    executor : concurrent.futures.Executor, optional
        Run chunks on this executor (e.g. ``ProcessPoolExecutor``, or Dask's ``Client(...).get_executor()``);
        default: in this process, runs of a chunk on ``workers`` threads.
    workers : int, optional
        Threads for the local run (default ``os.cpu_count()``); with an executor, threads per task (default 1).
    processes : bool
        Without an executor, run sweeps of 200 runs or more on a ``ProcessPoolExecutor`` with one process per
        core (measured faster than threads, docs/performance.md) when the scenario source pickles and
        ``workers`` is not given; else threads in this process.
    chunk_size : int, optional
        Runs per task (default: about four chunks per worker, at most 100 runs, so that per-task overhead
        stays small and progress and the output file advance steadily).
    progress : bool
        Show a tqdm progress bar (on stderr).
    **simulate_kwargs
        Passed to :func:`hysfuzz.simulate` (``T``, ``dt``, ``substeps``, ``tau``, ``rtol``, ...).

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError
        Bad arguments or an ``out`` file of another sweep, before any run.
    OutputExistsError
        ``out`` exists, ``resume=False`` and not ``force``.

    Examples
    --------
    >>> from hysfuzz.sweep import sweep
    >>> res = sweep("example1", {"plant.a": [0.5, 1.0, 1.5], "seed": [0, 1]}, progress=False)  # doctest: +SKIP
    >>> res.table[["plant.a", "seed", "mse"]]  # doctest: +SKIP
    """
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES} (got {mode!r})")
    if not (isinstance(scenario, (str, Scenario)) or callable(scenario)):
        raise ParameterError(f"scenario must be an example name, a Scenario or a callable (got {scenario!r})")
    if isinstance(scenario, str) and scenario not in examples.EXAMPLES:
        raise ParameterError(f"scenario must be one of {sorted(examples.EXAMPLES)} (got {scenario!r})")
    if executor is not None and not isinstance(executor, Executor):
        raise ParameterError(f"executor must be a concurrent.futures.Executor (got {type(executor).__name__})")
    for nm, v in (("workers", workers), ("chunk_size", chunk_size)):
        if v is not None and (not isinstance(v, int) or v < 1):
            raise ParameterError(f"{nm} must be a positive integer (got {v!r})")
    if not (np.isfinite(after) and after >= 0):
        raise ParameterError(f"after must be finite and >= 0 (got {after!r})")
    known = set(inspect.signature(simulate).parameters) - {"scenario", "controller", "mode", "x0", "z0",
                                                           "raise_on_failure"}
    bad = set(simulate_kwargs) - known
    if bad:
        raise ParameterError(f"unknown simulate option(s) {sorted(bad)}; known: {sorted(known)}")
    plan = _plan(parameters, runs, seed)
    names = list(dict.fromkeys(k for p in plan for k in p))
    for p in plan:
        if list(p) != names:
            raise ParameterError("every run must set the same parameters, in the same order")
    for k in names:
        if k in (*_ROW_FIXED, *_ROW_TAIL):
            raise ParameterError(f"parameter name {k!r} clashes with a column of the result table")
    columns = [*_ROW_FIXED, *names, *_ROW_TAIL]
    ncpu = os.cpu_count() or 1
    threads = workers or (1 if executor is not None else ncpu)
    spec = _Spec(source=scenario, controller=controller, mode=mode, sim=dict(simulate_kwargs), after=float(after),
                 threads=threads, trajectories=trajectories)
    # check the first run's names and values before any work: build its scenario and controller
    runtime0, cattrs0, build0 = _split_params(plan[0], controller)
    sc0 = _build(spec, build0)
    ctrl0 = _controller(sc0, controller, cattrs0)
    _initial(sc0, ctrl0, runtime0)

    path = Path(out) if out is not None else None
    done: dict[int, dict[str, str]] = {}
    if path is not None:
        if path.exists() and (force or not resume):
            if not force:
                raise OutputExistsError(f"{path} exists; pass resume=True to continue it or force=True to overwrite")
            path.unlink()
        if path.exists():
            done = _read_done(path, columns, plan)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", newline="") as fh:
                csv.writer(fh).writerow(columns)
    todo = [(i, p) for i, p in enumerate(plan) if i not in done]
    n_workers = ncpu if executor is None else max(1, getattr(executor, "_max_workers", ncpu))
    cs = chunk_size or max(1, min(100, math.ceil(len(todo) / (4 * n_workers)) if todo else 1))
    chunks = [todo[i : i + cs] for i in range(0, len(todo), cs)]

    from tqdm import tqdm  # the console bar (stderr): tqdm.auto warns in notebooks without ipywidgets

    label = scenario if isinstance(scenario, str) else getattr(scenario, "name", "sweep")
    bar = tqdm(total=len(plan), initial=len(done), disable=not progress, desc=f"sweep {label}", unit="run")
    rows: list[dict[str, Any]] = [dict(r) for r in done.values()]
    trajs: dict[int, SimulationResult] = {}
    t0 = time.perf_counter()

    def collect(results: list[tuple[dict[str, Any], Any]]) -> None:
        if path is not None and results:
            buf = io.StringIO()
            w = csv.writer(buf)
            for row, _ in results:
                w.writerow([_fmt(row.get(k, "")) for k in columns])
            with open(path, "a", newline="") as fh:
                fh.write(buf.getvalue())
                fh.flush()
        for row, res in results:
            rows.append(row)
            if res is not None:
                trajs[row["run"]] = res
        bar.update(len(results))

    own = None
    if executor is None and processes and ncpu > 1 and len(todo) >= _PROCESS_MIN_RUNS and workers is None:
        try:
            pickle.dumps(spec)
        except Exception:  # a lambda or local build function: stay with threads
            pass
        else:
            own = executor = ProcessPoolExecutor(ncpu)
            spec = dataclasses.replace(spec, threads=1)
            cs = chunk_size or max(1, min(100, math.ceil(len(todo) / (4 * ncpu))))
            chunks = [todo[i : i + cs] for i in range(0, len(todo), cs)]
    try:
        if executor is None:
            for ch in chunks:
                collect(_run_chunk(spec, ch))
        else:
            futs = [executor.submit(_run_chunk, spec, ch) for ch in chunks]
            try:
                for f in as_completed(futs):
                    collect(f.result())
            except BaseException:
                for f in futs:
                    f.cancel()
                raise
    finally:
        bar.close()
        if own is not None:
            own.shutdown(cancel_futures=True)
    return SweepResult(table=_table(rows, columns), trajectories=trajs, path=path,
                       wall_s=time.perf_counter() - t0, parameters=names)

