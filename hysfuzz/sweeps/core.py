"""Batched closed-loop runs: grids or random draws of parameters, on all local cores, any Executor or Dask.

``sweep(scenario, parameters)`` runs one simulation per variant and returns a table of metrics per run.

How a parameter name maps onto a run: :mod:`hysfuzz.sweeps.params` (the construction path: the builder,
:meth:`hysfuzz.Controller.replace`, the initial states; a name that cannot be applied is refused before any run,
listing those that can). How one run executes (the compiled fast path or :func:`hysfuzz.simulate`):
:mod:`hysfuzz.sweeps.runner`. Where the runs are kept, resumed and shared between writers: the SQLite store of
:mod:`hysfuzz.sweeps.store`; ``out`` (CSV or Parquet) is an export of it.

Metrics per run: ``mse`` (34) over the whole grid, ``mse_after`` (t >= ``after``), ``max_abs_e``,
``max_abs_u``; ``status`` ("ok" or "failed"), ``error`` and ``resolved`` (the full parameter set, JSON).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import inspect
import json
import math
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from concurrent.futures.process import BrokenProcessPool
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .. import examples
from .._io import atomic_write
from .._preflight import check_file
from ..errors import HysfuzzError, OutputExistsError, ParameterError
from ..scenario import Scenario
from ..simulation import MODES, SimulationResult, simulate
from ..simulation.run import check_horizon, check_size
from ..simulation.sampled import _Sampled
from . import params as P
from .distributions import _describe, _is_random, _plan
from .runner import METRICS, _run_chunk, _Spec, prepare
from .store import _HOST, LEASE_S, Store, check_export, store_path
from .workers import process_pool

__all__ = ["sweep", "SweepResult", "METRICS"]

_ROW_FIXED = ("run",)
#: local sweeps of at least this many runs use one process per core (measured faster than threads, see
#: docs/performance.md); smaller ones, unpicklable builders and ``workers=`` use threads in this process
_PROCESS_MIN_RUNS = 200
_ROW_TAIL = ("status", "error", *METRICS, "wall_s", "resolved")
#: the smallest default claim near the end of a sweep (two batches of the batched loop)
_CHUNK_MIN = 16
#: how often a writer with nothing left to claim looks at the runs other writers hold (s)
_WAIT_S = 0.2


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
    df["resolved"] = df["resolved"].fillna("").astype(str)
    for k in columns:
        if k in _ROW_FIXED or k in _ROW_TAIL:
            continue
        conv = pd.to_numeric(df[k], errors="coerce")
        if not conv.isna().any():
            df[k] = conv
    return df.sort_values("run").reset_index(drop=True)


def _version() -> str:
    try:
        return metadata.version("hysfuzz")
    except metadata.PackageNotFoundError:  # a source tree
        return "0.1.0+unknown"


#: the Scenario fields the fingerprint takes from the closed loop's serialization (the sampled io) rather than
#: from their values; every other field of the Scenario enters by its value (tests/test_sweep_store.py checks
#: that a change of any one field, alone, is refused on resume)
_FINGERPRINT_BY_IO = ("plant", "reference", "controllers")


def _fingerprint(spec: _Spec, first: P.Setup) -> str:
    """A hash of the closed loop the first run builds (plant, hysteresis, reference, controller), its start
    (x0, the hysteresis state, u0, z0), the swept controller's arguments and every other field of its Scenario
    (name, x0, T, u0, omega0, u_max, du_max, adaptation_when_saturated, check_gain_sign, paper, description,
    and the sensor and observer by their constructor arguments)."""
    sc = first.scenario
    io = _Sampled(sc, first.controller, {"dt": 1e-3, "substeps": 1}).io  # settings: own fields
    h = hashlib.sha256(io.serialize().encode())
    h.update(np.asarray(first.X0, dtype=float).tobytes())
    fields = {f.name: P.jsonable(getattr(sc, f.name)) for f in dataclasses.fields(sc)
              if f.name not in _FINGERPRINT_BY_IO}
    for nm in P.FEEDBACK:  # the sensor and the observer by their constructor arguments (None without them)
        obj = getattr(sc, nm)
        fields[nm] = None if obj is None else {"type": type(obj).__name__, **obj.parameters()}
    fields["controller"] = P.jsonable(dict(first.controller._init_args))
    h.update(json.dumps(fields, sort_keys=True, default=repr).encode())
    return h.hexdigest()[:32]


def _specification(scenario: Any, controller: str, mode: str, after: float, sim: Mapping[str, Any],
                   T: float, parameters: Any, runs: int | None, seed: int, plan_json: list[str],
                   fingerprint: str) -> dict[str, Any]:
    """The complete specification of a sweep (what its hash identifies); one field per item."""
    defaults = {k: p.default for k, p in inspect.signature(simulate).parameters.items()
                if p.default is not inspect.Parameter.empty and k not in ("controller", "mode", "x0", "z0",
                                                                          "raise_on_failure", "T")}
    opts = {**defaults, **{k: v for k, v in sim.items() if k != "T"}}
    inner = P.unwrap(scenario)  # an output-feedback source: its kind is that of the source it wraps
    kind = "example" if isinstance(inner, str) else "Scenario" if isinstance(inner, Scenario) else "build"
    spec: dict[str, Any] = {
        "scenario": P.source_label(scenario), "scenario_kind": kind, "scenario_fingerprint": fingerprint,
        "controller": controller, "mode": mode, "T": float(T), **P.jsonable(opts), "after": float(after),
        "parameters": _describe(parameters), "runs": len(plan_json), "draw_seed": int(seed),
        "plan": hashlib.sha256("\n".join(plan_json).encode()).hexdigest()[:32], "version": _version(),
    }
    if not _is_random(parameters):
        spec["draw_seed"] = None  # a grid or a list: the seed of the draws plays no part
    return spec


def _spec_id(spec: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:24]


def _export(path: Path, table: Any) -> None:
    """Write ``table`` to ``path`` atomically: Parquet for ``.parquet``, else CSV."""
    if path.suffix == ".parquet":
        atomic_write(path, lambda fh: table.to_parquet(fh, index=False))
    else:
        atomic_write(path, lambda fh: table.to_csv(fh, index=False), binary=False)


class _Terminated(SystemExit):
    """SIGTERM during a sweep: unwinds like an exception (claims released, partial export), exit 143."""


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
    store: str | os.PathLike | None = None,
    resume: bool = True,
    force: bool = False,
    executor: Executor | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: bool = True,
    processes: bool = True,
    fast: bool = True,
    **simulate_kwargs: Any,
) -> SweepResult:
    """Run many variants of a closed loop and tabulate their metrics.

    Parameters
    ----------
    scenario : str, Scenario or callable
        An example name (``"example1"``), a fixed Scenario (only initial states and controller arguments can
        vary), or ``build(params) -> Scenario`` receiving the builder parameters of a run as a dict
        (:mod:`hysfuzz.sweeps.params`). With a process-based executor the callable must be picklable (a
        module-level function; Dask uses cloudpickle, which also takes lambdas).
    parameters : dict or list of dict
        ``{name: values}``: the grid of all combinations; ``{name: Distribution}`` (:func:`uniform`,
        :func:`normal`, :func:`integers`, ...; constants allowed): ``runs`` random draws from
        ``numpy.random.default_rng(seed)``; or an explicit list of ``{name: value}``. Names:
        :mod:`hysfuzz.sweeps.params` (``x0[i]``, ``z0[i]``, ``u0``, ``omega0``, ``<controller>.<arg>[i]``,
        builder keywords such as ``seed`` or ``plant.a``).
    runs : int, optional
        Number of random draws (random parameters only).
    seed : int
        Seed of the random draws.
    controller : str
        The controller of the scenario to run.
    mode : {"sampled", "continuous"}
        Simulation mode (the sampled mode has the compiled fast path). Default ``"sampled"``.
    after : float
        ``mse_after`` is the MSE over t >= after (s).
    trajectories : bool
        Keep each run's :class:`~hysfuzz.SimulationResult` computed in this call (every run through
        ``simulate``).
    out : path, optional
        Export of the table: Parquet for a ``.parquet`` name (needs pyarrow), else CSV; written atomically when
        the sweep ends or is interrupted. The store is ``<out without suffix>.sweep.sqlite`` beside it
        (docs/sweep.md). An ``out`` that is the store (the same file by any spelling) or ends in ``.sqlite``
        is refused.
    store : path, optional
        The SQLite store of the sweep (default: from ``out``; neither: in memory, nothing kept).
    resume : bool
        Continue an existing store of the same sweep (default); one of another specification is refused
        (``ParameterError`` naming the differing fields). False: an existing store is an error unless
        ``force``.
    force : bool
        Replace an existing store and export (starts afresh).
    executor : concurrent.futures.Executor, optional
        Run chunks on this executor (e.g. Dask's ``Client(...).get_executor()``); this process writes the
        store. Default: in this process, runs of a chunk on ``workers`` threads, or a process pool.
    workers : int, optional
        Threads for the local run (default ``os.cpu_count()``); with an executor, threads per task (default 1).
    processes : bool
        Without an executor, run sweeps of 200 runs or more on a process pool with one process per core
        (measured faster than threads, docs/performance.md) when the scenario source pickles and
        ``workers`` is not given; its workers die with this process. Else threads in this process.
    chunk_size : int, optional
        Runs per task (default: about four chunks per worker, at most 100 runs).
    progress : bool
        Show a tqdm progress bar (on stderr).
    fast : bool
        Allow the compiled fast path (sampled mode); False runs every run through :func:`hysfuzz.simulate`
        (the general path; same numbers to rounding, slower).
    **simulate_kwargs
        Passed to :func:`hysfuzz.simulate` (``T``, ``dt``, ``substeps``, ``tau``, ``rtol``, ...).

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError
        Bad arguments (the horizon and step rules of ``run``), a name that cannot be applied, or a store of
        another sweep: before any run.
    OutputExistsError
        The store exists, ``resume=False`` and not ``force``.
    StoreError
        The store file is empty, not SQLite, a foreign database, of another schema or damaged; its runs are
        not its specification's (a run deleted, inserted or edited: on opening and before the export); SQLite
        fails on it (read-only, a full disk, locked, an I/O error). One line naming the file.

    Examples
    --------
    >>> from hysfuzz.sweeps import sweep
    >>> res = sweep("example1", {"plant.a": [0.5, 1.0, 1.5], "seed": [0, 1]}, progress=False)  # doctest: +SKIP
    >>> res.table[["plant.a", "seed", "mse"]]  # doctest: +SKIP
    """
    # -- every check before any run --------------------------------------------------------------------------
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES} (got {mode!r})")
    inner = P.unwrap(scenario)
    if not (isinstance(inner, (str, Scenario)) or callable(inner)):
        raise ParameterError(f"scenario must be an example name, a Scenario or a callable (got {scenario!r})")
    if isinstance(inner, str) and inner not in examples.EXAMPLES:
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
    path = Path(out) if out is not None else None
    spath = store_path(out, store)
    if path is not None and path.suffix == ".parquet" and not (importlib.util.find_spec("pyarrow")
                                                              or importlib.util.find_spec("fastparquet")):
        raise ParameterError(f"out={str(path)!r}: a Parquet export needs pyarrow (pip install pyarrow); "
                             "or use a .csv name")
    plan = _plan(parameters, runs, seed)
    names = list(dict.fromkeys(k for p in plan for k in p))
    for p in plan:
        if list(p) != names:
            raise ParameterError("every run must set the same parameters, in the same order")
    for k in names:
        if k in (*_ROW_FIXED, *_ROW_TAIL):
            raise ParameterError(f"parameter name {k!r} clashes with a column of the result table")
    P.check_names(scenario, controller, plan[0])
    first = P.setup(scenario, controller, plan[0])  # the first run's values, built before any run
    T_given = simulate_kwargs.get("T")
    T, dt, N = check_horizon(first.scenario.T if T_given is None else T_given, simulate_kwargs.get("dt", 1e-3))
    check_size(first.scenario, first.controller, T, dt)  # one run's samples x signals, before any run
    if out is not None:
        check_file(out, name="out", force=True)  # a folder, a dangling link, a read-only folder: before any run
    check_export(out, spath)  # the export is not the store
    sim = dict(simulate_kwargs)
    columns = [*_ROW_FIXED, *names, *_ROW_TAIL]
    ncpu = os.cpu_count() or 1
    threads = workers or (1 if executor is not None else ncpu)
    spec = _Spec(source=scenario, controller=controller, mode=mode, sim=sim, after=float(after),
                 threads=threads, trajectories=trajectories, fast=bool(fast))
    plan_json = [json.dumps(P.jsonable(p), default=repr) for p in plan]
    spec_doc = _specification(scenario, controller, mode, after, sim, T, parameters, runs, seed, plan_json,
                              _fingerprint(spec, first))
    sid = _spec_id(spec_doc)
    spec = dataclasses.replace(spec, key=sid)
    if spath is not None and path is not None and path.exists() and not spath.exists():
        if not force:
            raise OutputExistsError(
                f"{path} exists without its store {spath} (written by an older hysfuzz or another program); "
                "move it away or pass force=True (--force) to overwrite it")
    if path is not None and not resume and not force and path.exists():
        raise OutputExistsError(f"{path} exists; pass resume=True to continue it or force=True to overwrite")
    st = Store.open(spath, sid, spec_doc, columns, plan_json, version=_version(), resume=resume, force=force)
    try:
        return _execute(st, spec, plan, columns, names, scenario, executor, workers, chunk_size, progress,
                        processes, path, ncpu)
    finally:
        st.close()


def _say_waiting(st: Store) -> bool:
    """Say once on stderr, whatever ``progress``, which writers hold the runs this one waits for and until when
    (a writer of this host while its process lives; one of another host until its lease lapses, :data:`LEASE_S`
    after its last write). Returns True once said."""
    held = st.claimants()
    if not held:
        return False
    parts = []
    for host, pid, heartbeat, n in held:
        if host == _HOST:
            until = "until it exits"
        else:
            end = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(heartbeat + LEASE_S))
            until = f"until its lease ends at {end} unless it writes again"
        parts.append(f"{n} run(s) claimed by pid {pid} on {host}, {until}")
    where = st.path or "(in memory)"
    print(f"sweep: waiting for another writer of {where}: {'; '.join(parts)}", file=sys.stderr, flush=True)
    return True


def _execute(st: Store, spec: _Spec, plan: list[dict], columns: list[str], names: list[str], scenario: Any,
             executor: Executor | None, workers: int | None, chunk_size: int | None, progress: bool,
             processes: bool, path: Path | None, ncpu: int) -> SweepResult:
    st.reclaim_stale()
    n_done0 = len(st.done_runs())
    n_todo = len(plan) - n_done0
    own = None
    if executor is None and processes and ncpu > 1 and n_todo >= _PROCESS_MIN_RUNS and workers is None:
        try:
            pickle.dumps(spec)
        except Exception:  # a lambda or local build function: stay with threads
            pass
        else:
            spec = dataclasses.replace(spec, threads=1)
            prepare(spec, plan[0])  # the compiled loops, built once here: the forked workers inherit them
            own = executor = process_pool(ncpu)
    n_workers = ncpu if executor is None or own is not None else max(1, getattr(executor, "_max_workers", ncpu))
    cs = chunk_size or max(1, min(100, math.ceil(n_todo / (4 * n_workers)) if n_todo else 1))
    left = [n_todo]  # runs not yet claimed by this writer (an estimate when other writers share the store)

    def size() -> int:
        """Runs per claim: ``cs``, or with the default chunk size fewer near the end (about one in
        ``2 * workers`` of what is left, at least :data:`_CHUNK_MIN`) so that the workers finish together."""
        if chunk_size is not None:
            return cs
        return max(min(cs, _CHUNK_MIN), min(cs, math.ceil(left[0] / (2 * n_workers))))

    def claim() -> list[int]:
        got = st.claim(size())
        left[0] = max(0, left[0] - len(got))
        return got

    from tqdm import tqdm  # the console bar (stderr): tqdm.auto warns in notebooks without ipywidgets

    bar = tqdm(total=len(plan), initial=n_done0, disable=not progress, desc=f"sweep {P.source_label(scenario)}",
               unit="run")
    trajs: dict[int, SimulationResult] = {}
    t0 = time.perf_counter()

    def collect(results: list[tuple[dict[str, Any], Any]]) -> None:
        n = st.finish([row for row, _ in results])
        for row, res in results:
            if res is not None:
                trajs[row["run"]] = res
        bar.update(n)

    old_term = None
    if threading.current_thread() is threading.main_thread():
        def _on_term(signum: int, frame: Any) -> None:
            raise _Terminated(128 + signal.SIGTERM)

        old_term = signal.signal(signal.SIGTERM, _on_term)
    inflight: dict[Any, list[int]] = {}
    told = False
    try:
        while True:
            if executor is None:
                got = claim()
                if got:
                    collect(_run_chunk(spec, [(i, plan[i]) for i in got]))
                    continue
            else:
                while len(inflight) < 2 * n_workers:
                    got = claim()
                    if not got:
                        break
                    inflight[executor.submit(_run_chunk, spec, [(i, plan[i]) for i in got])] = got
                if inflight:
                    ready, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                    for f in ready:
                        inflight.pop(f)
                        collect(f.result())
                    continue
            c = st.counts()
            if c["claimed"] == 0 and c["todo"] == 0:
                break
            if not told:
                told = _say_waiting(st)
            time.sleep(_WAIT_S)  # other writers hold the last runs: wait for them (or for their claims to lapse)
            st.reclaim_stale()
    except BrokenProcessPool as exc:
        raise HysfuzzError(
            f"a worker process died ({exc}); the finished runs are in the store "
            f"{st.path or '(in memory)'}: run the same sweep again to resume it"
        ) from None
    finally:
        for f in inflight:
            f.cancel()
        bar.close()
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        st.verify()  # the runs exported are the specification's (another writer or a hand may have edited it)
        table = _table(st.rows(), columns)
        if path is not None:
            _export(path, table)
    return SweepResult(table=table, trajectories=trajs, path=path if path is not None else st.path,
                       wall_s=time.perf_counter() - t0, parameters=names)
