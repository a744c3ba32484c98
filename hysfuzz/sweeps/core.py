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
In the sampled mode with a C compiler available, runs share one compiled loop (:mod:`hysfuzz.simulation.compiled`) and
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

import dataclasses
import inspect
import math
import os
import pickle
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from .. import examples
from .._preflight import check_file
from .._validate import positive
from ..errors import ParameterError
from ..scenario import Scenario
from ..simulation import MODES, SimulationResult, check_size, simulate
from . import csvfile
from .distributions import _plan
from .runner import METRICS, _build, _controller, _initial, _run_chunk, _Spec, _split_params

__all__ = ["sweep", "SweepResult", "METRICS"]

_ROW_FIXED = ("run",)
#: local sweeps of at least this many runs use one process per core (measured faster than threads, see
#: docs/performance.md); smaller ones, unpicklable builders and ``workers=`` use threads in this process
_PROCESS_MIN_RUNS = 200
_ROW_TAIL = ("status", "error", *METRICS, "wall_s")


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
    >>> from hysfuzz.sweeps import sweep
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
    # sizes before any run: one run's samples x signals (the runs themselves were bounded by _plan)
    T_run = positive("T", simulate_kwargs.get("T", sc0.T))
    check_size(sc0, ctrl0, T_run, positive("dt", simulate_kwargs.get("dt", 1e-3)))
    if out is not None:
        check_file(out, name="out", force=True)  # a folder, a dangling link, a read-only folder: before any run

    path = Path(out) if out is not None else None
    done: dict[int, dict[str, str]] = {}
    if path is not None:
        done = csvfile.prepare(path, columns, plan, resume=resume, force=force)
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
            csvfile.append_rows(path, columns, [row for row, _ in results])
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
