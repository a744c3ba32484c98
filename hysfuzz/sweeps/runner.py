"""One sweep run and one chunk of runs: the compiled fast path, the per-run simulate() path, the metrics.

:func:`run_one` is the unit of one run and :func:`_run_chunk` the unit of work sent to an executor (module
level, picklable). Every run is built through the construction path of :mod:`hysfuzz.sweeps.params`
(the builder, :meth:`~hysfuzz.Controller.replace`); the fast path only decides which compiled loop runs it.

The fast path
-------------
In the sampled mode with a C compiler, a run's metrics come from a compiled loop (:mod:`hysfuzz.simulation.compiled`)
shared by every run whose closed loop is the same CasADi Function. Which names change that Function is decided
by trial builds through the same construction path, once per sweep:

* a builder keyword that the construction path accepts as a CasADi symbol (example 1's ``a``) becomes an input
  of one loop: the symbolic build IS the construction path, so every quantity the builder derives from it is
  derived symbolically;
* a controller argument that the controller's :meth:`~hysfuzz.Controller.parametric` takes as a scalar symbol
  (the IAFC's ``gamma1``, ``gamma2``, ``c``, ``d``, ``beta``, ``direction_band``, ``direction_width``; the ABC's
  ``gamma``, ``eta``, ``robust_eps``, ``rho_hat0``, ``D_hat0``) becomes an input of one loop: the loop is the numeric
  construction made a template by the controller itself, which derives again whatever depends on the symbol; the
  template is checked against the construction path at two values before it is used (a vector argument given as
  one number, the ABC's ``c`` or ``Gamma`` broadcast by the constructor, is not a template input);
* a name whose change leaves the serialized closed loop unchanged (``seed``, ``iafc.theta_f0[i]``, the initial
  states) only changes the run's initial state, which comes from the run's numeric build;
* every other name gives one compiled loop per distinct value (cached on disk).

A scenario with a sensor and an observer (output feedback) takes the fast path like any other: the template's
loop carries the sensor's and the observer's states (their initial values from each run's own scenario), and the
controller reads the estimate. A run that sets an argument of the sensor or the observer (``sensor.<arg>``,
``observer.<arg>``) is a :func:`hysfuzz.simulate` (the general path).

``tests/test_sweep_params.py`` checks, for every sweepable name of the examples, that the fast path and the
general path (:func:`hysfuzz.simulate` of the objects built with the value) agree.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections import OrderedDict
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import casadi as ca
import numpy as np

from ..errors import HysfuzzError
from ..simulation import SimulationResult, simulate
from ..simulation import batched as _batched
from ..simulation.sampled import _Sampled, initial_feedback
from . import params as P

METRICS = ("mse", "mse_after", "max_abs_e", "max_abs_u")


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
    key: str = ""  # the sweep's specification hash (caches compiled templates per sweep source)
    fast: bool = True  # False: every run through simulate() (the general path)
    #: run the fast path's runs B at a time in the batched loop (hysfuzz.simulation.batched); read in the
    #: parent when the spec is made, so process and Dask workers follow the caller's setting
    batched: bool = dataclasses.field(default_factory=lambda: _batched.batched_loop_setting() is not False)


def _settings(spec: _Spec) -> dict[str, Any]:
    return {"dt": spec.sim.get("dt", 1e-3), "substeps": spec.sim.get("substeps", 4)}


# -------------------------------------------------------------------------- the compiled fast path
class _Template:
    """One compiled parametric loop: the sampled closed loop with the symbolic parameters as inputs."""

    def __init__(self, spec: _Spec, sym_build: list[str], sym_ctrl: list[str], fixed_build: dict,
                 fixed_changes: dict, first_ctrl: dict, compile_: bool = True) -> None:
        syms = {k: ca.SX.sym(k.replace(".", "_")) for k in [*sym_build, *sym_ctrl]}
        sc = P.build(spec.source, {**fixed_build, **{k: syms[k] for k in sym_build}}, spec.controller)
        ctrl = sc.controller(spec.controller)
        numeric = {**fixed_changes, **{k: first_ctrl[k] for k in sym_ctrl}}
        if numeric:  # the numeric construction (its derived quantities), then the controller's own template
            ctrl = ctrl.replace(**numeric)
        if sym_ctrl:  # Controller.parametric re-derives what depends on the symbols; checked by _verify below
            ctrl = ctrl.parametric({k: syms[k] for k in sym_ctrl})
        if sym_build:
            sc.plant.allow_free_symbols()
        self.names = [*sym_build, *sym_ctrl]
        p = ca.vertcat(*[syms[k] for k in self.names]) if self.names else None
        self.runner = _Sampled(sc, ctrl, _settings(spec), params=p)
        if sym_ctrl:
            self._verify(spec, fixed_build, fixed_changes, sym_build, sym_ctrl, first_ctrl)
        if not compile_:
            return
        loop = self.runner.compiled()
        if loop is None:
            raise _NoFastPath("no C compiler (or compilation failed)")
        self.loop = loop


    def _verify(self, spec: _Spec, fixed_build: dict, fixed_changes: dict, sym_build: list[str],
                sym_ctrl: list[str], first_ctrl: dict) -> None:
        """The parametric sample equals the construction path's at two parameter values, at random states.

        Raises _Mismatch otherwise (e.g. a constructor argument the class reads through ``float()``).
        """
        rng = np.random.default_rng(0)
        io = self.runner.io
        nX = io.size1_in(0)
        base = {**{k: first_ctrl[k] for k in sym_ctrl}}
        for scale in (1.0, 1.37):
            vals = {k: float(base[k]) * scale + (0.011 if scale != 1.0 else 0.0) for k in sym_ctrl}
            bvals = {}
            for k in sym_build:  # any value works: the builder took the symbol; use 1 + scale / 10
                bvals[k] = 1.0 + scale / 10
            sc = P.build(spec.source, {**fixed_build, **bvals}, spec.controller)
            ctrl = sc.controller(spec.controller).replace(**{**fixed_changes, **vals})
            ref = _Sampled(sc, ctrl, _settings(spec)).io
            pv = np.array([bvals[k] if k in bvals else vals[k] for k in self.names])
            for _ in range(4):
                X = rng.uniform(-0.5, 0.5, nX)
                t = float(rng.uniform(0, 5))
                a = [np.asarray(v).ravel() for v in io(X, t, pv)]
                b = [np.asarray(v).ravel() for v in ref(X, t, np.zeros(0))]
                same = [np.allclose(x, y, rtol=1e-12, atol=1e-12, equal_nan=True) for x, y in zip(a, b, strict=True)]
                if not all(same):
                    raise _Mismatch(sym_ctrl)


class _NoFastPath(Exception):
    pass


class _Mismatch(Exception):
    """A controller argument whose parametric template does not reproduce the construction path (_Template._verify)."""


_TEMPLATES: OrderedDict[tuple, Any] = OrderedDict()
_TEMPLATES_MAX = 64


def _cache_put(key: tuple, value: Any) -> None:
    _TEMPLATES[key] = value
    while len(_TEMPLATES) > _TEMPLATES_MAX:
        _TEMPLATES.popitem(last=False)


def _perturbed(v: Any) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return not v
    if isinstance(v, (int, np.integer)):
        return int(v) + 1
    if isinstance(v, (float, np.floating)):
        return float(v) * 1.5 + 0.125
    if isinstance(v, np.ndarray) and v.dtype.kind == "f":
        return v * 1.5 + 0.125
    raise TypeError(type(v).__name__)


def _io_source(spec: _Spec, build_kw: dict, changes: dict) -> str:
    sc = P.build(spec.source, build_kw, spec.controller)
    ctrl = sc.controller(spec.controller)
    if changes:
        ctrl = ctrl.replace(**changes)
    return _Sampled(sc, ctrl, _settings(spec)).io.serialize()


def _parametric_scalar(spec: _Spec, build_kw: dict, changes: dict, k: str) -> bool:
    """The controller's :meth:`~hysfuzz.Controller.parametric` takes the argument ``k`` as a scalar symbol."""
    try:
        ctrl = P.build(spec.source, build_kw, spec.controller).controller(spec.controller)
        ctrl = ctrl.replace(**changes) if changes else ctrl
        return ctrl.parametric_shapes().get(k) == ()
    except Exception:
        return False


def _loop_input_ok(spec: _Spec, build_kw: dict, changes: dict, k: str) -> bool:
    """The controller argument ``k`` as a symbol gives the construction path's sample at two values."""
    try:
        _Template(spec, [], [k], dict(build_kw), {x: y for x, y in changes.items() if x != k}, {k: changes[k]},
                  compile_=False)
    except Exception:  # _Mismatch, or the symbol reached a part that needs a number
        return False
    return True


def _real(v: Any) -> bool:
    return isinstance(v, (float, np.floating))


def _classify(spec: _Spec, build_kw: dict, changes: dict) -> tuple[list[str], list[str], list[str], list[str]]:
    """Sort a run's builder keywords and controller arguments, once per sweep, by trial builds.

    Returns (symbolic builder keywords, symbolic controller arguments, initial-only builder keywords,
    initial-only controller arguments); see the module docstring.
    """
    sym_build, sym_ctrl, init_build, init_ctrl = [], [], [], []
    base_src = None
    for kind, kws in (("build", build_kw), ("ctrl", changes)):
        for k, v in kws.items():
            if _real(v):
                if kind == "build":
                    try:  # the builder takes the symbol: the symbolic build IS the construction path
                        sc = P.build(spec.source, {**build_kw, k: ca.SX.sym(k)}, spec.controller)
                        sc.controller(spec.controller).replace(**changes) if changes else None
                        sym_build.append(k)
                        continue
                    except Exception:  # the construction path takes numbers only for k
                        pass
                elif _parametric_scalar(spec, build_kw, changes, k) and _loop_input_ok(spec, build_kw, changes, k):
                    sym_ctrl.append(k)
                    continue
            try:
                if base_src is None:
                    base_src = _io_source(spec, build_kw, changes)
                if kind == "build":
                    same = _io_source(spec, {**build_kw, k: _perturbed(v)}, changes) == base_src
                else:
                    same = _io_source(spec, build_kw, {**changes, k: _perturbed(v)}) == base_src
                if same:
                    (init_build if kind == "build" else init_ctrl).append(k)
            except Exception:  # cannot tell: one loop per value
                continue
    return sym_build, sym_ctrl, init_build, init_ctrl


def _key_json(d: Mapping[str, Any]) -> str:
    if not d:  # the common case (every swept name is a loop input or an initial state): no encoding needed
        return "{}"
    return json.dumps(P.jsonable(dict(d)), sort_keys=True, default=repr)


def _template_for(spec: _Spec, build_kw: dict, changes: dict) -> tuple[_Template, list[float]] | None:
    if isinstance(spec.source, str):
        # a built-in example by its name and builder (a registry entry replaced under the same name is another
        # source): its sweeps in this process share the classification and the templates
        src_key = (spec.source, id(P.examples.EXAMPLES.get(spec.source)))
    else:  # a Scenario or a build function by the sweep's specification hash (an id could be reused)
        src_key = spec.key or id(spec.source)
    key0 = (src_key, spec.controller, tuple(build_kw), tuple(changes), *_settings(spec).values())
    names = _TEMPLATES.get(("names", *key0))
    if names is None:
        names = _classify(spec, build_kw, changes)
        _cache_put(("names", *key0), names)
    sym_build, sym_ctrl, init_build, init_ctrl = names
    fixed_build = {k: v for k, v in build_kw.items() if k not in sym_build}
    fixed_changes = {k: v for k, v in changes.items() if k not in sym_ctrl}
    struct_build = {k: v for k, v in fixed_build.items() if k not in init_build}
    struct_ctrl = {k: v for k, v in fixed_changes.items() if k not in init_ctrl}
    key = (*key0, _key_json(struct_build), _key_json(struct_ctrl))
    if key not in _TEMPLATES:
        try:
            _cache_put(key, _Template(spec, sym_build, sym_ctrl, fixed_build, fixed_changes,
                                      {k: changes[k] for k in sym_ctrl}))
        except _Mismatch:  # not a valid loop input after all: one loop per value of these arguments
            _cache_put(("names", *key0), (sym_build, [], init_build, init_ctrl))
            return _template_for(spec, build_kw, changes)
        except Exception:  # no compiler, or a symbol reached a part that needs numbers: per-run simulate()
            _cache_put(key, None)
    tpl = _TEMPLATES[key]
    if tpl is None:
        return None
    values = [float(build_kw[k]) if k in build_kw else float(changes[k]) for k in tpl.names]
    return tpl, values


def prepare(spec: _Spec, params: Mapping[str, Any]) -> None:
    """Classify the names and build (or load) the compiled loops of a run, into this process's cache.

    Called by a local sweep before it starts its worker processes, which are forked from it and so start
    with the loops built once here instead of once each. Errors are left to the runs, which report them.
    """
    if not (spec.fast and spec.mode == "sampled" and not spec.trajectories):
        return
    try:
        got = _fast_setup(spec, P.setup(spec.source, spec.controller, params))
        if got is not None and spec.batched and not hasattr(got[0], "batched"):
            got[0].batched = _batched.compile_batched(got[0].runner.io, track_from=got[0].runner.diagnostics_from)
    except Exception:  # the run reports it (run_one)
        return


def _metrics_from_result(res: SimulationResult, after: float) -> dict[str, float]:
    e = res.e
    return {
        "mse": res.mse(), "mse_after": res.mse(after=after) if res.t[-1] >= after else float("nan"),
        "max_abs_e": float(np.max(np.abs(e))), "max_abs_u": float(np.max(np.abs(res.u_cmd))),
    }


def _slow_run(spec: _Spec, s: P.Setup) -> tuple[dict[str, Any], SimulationResult]:
    """The general path: :func:`hysfuzz.simulate` of the run's objects."""
    res = simulate(s.scenario, s.controller, mode=spec.mode, x0=s.x0, z0=s.z0, **spec.sim)
    return _metrics_from_result(res, spec.after), res


def _fast_setup(spec: _Spec, s: P.Setup) -> tuple[_Template, list[float], np.ndarray, int] | None:
    """(template, loop inputs, initial state, steps N) of one run on the fast path, or None where it does not apply:
    a run that sets an argument of the sensor or the observer (``sensor.<arg>``, ``observer.<arg>``) runs through
    simulate() (the general path); the templates are built from the source's sensor and observer."""
    if s.feedback:
        return None
    got = _template_for(spec, s.build_kw, s.changes)
    if got is None:
        return None
    tpl, pvals = got
    sc, ctrl = s.scenario, s.controller
    X0 = s.X0
    nxh = sc.plant.n + sc.plant.hysteresis.n_states
    # the sampled loop's direction memory, then the sensor's and the observer's states (output feedback), from
    # the run's own scenario and x0
    X0 = np.concatenate([X0, ctrl.initial_memory(X0[nxh]), initial_feedback(sc, s.x0)])
    T = sc.T if spec.sim.get("T") is None else spec.sim["T"]
    N = int(round(T / spec.sim.get("dt", 1e-3)))
    return tpl, pvals, X0, N


def _metrics_from_acc(spec: _Spec, tpl: _Template, s: P.Setup, acc: np.ndarray, N: int) -> dict[str, Any] | None:
    """The metrics of one run from the compiled loop's accumulators; None for a failure (simulate() then locates
    it and gives its message) and for anything non-finite the accumulators hold (a diagnostic, max |e|, max |u|:
    simulate() then decides, so the fast path never reports what the general path would not)."""
    ctrl = s.controller
    bound = spec.sim.get("state_bound", 1e8)
    ny = tpl.loop.ny
    lo, hi = acc[7::2][:ny], acc[8::2][:ny]  # kept from the first diagnostic on (the loops' track_from)
    d0 = tpl.runner.diagnostics_from
    dnames = tpl.runner.diagnostic_names
    diag = {nm: np.array([lo[d0 + j], hi[d0 + j]]) for j, nm in enumerate(dnames)}
    if not (all(np.isfinite(v).all() for v in diag.values()) and np.isfinite(acc[3]) and np.isfinite(acc[4])):
        return None
    flagged = ctrl.failure(diag)
    if acc[6] >= 0 or not acc[5] <= bound or (flagged is not None and np.any(flagged[0])):
        return None
    return {"mse": acc[0] / (N + 1), "mse_after": acc[1] / acc[2] if acc[2] > 0 else float("nan"),
            "max_abs_e": float(acc[3]), "max_abs_u": float(acc[4])}


def _fast_run(spec: _Spec, s: P.Setup) -> dict[str, Any] | None:
    """Metrics of one run by a compiled loop, or None when the fast path does not apply or the run failed."""
    got = _fast_setup(spec, s)
    if got is None:
        return None
    tpl, pvals, X0, N = got
    t = spec.sim.get("dt", 1e-3) * np.arange(N + 1)
    _, _, acc = tpl.loop.run(X0, t, np.array(pvals), store=False, t_after=spec.after)
    return _metrics_from_acc(spec, tpl, s, acc, N)


def _resolved(spec: _Spec, s: P.Setup) -> str:
    return json.dumps({**s.resolved(spec.source), "sim": P.jsonable(spec.sim)}, sort_keys=True)


def _batched_rows(spec: _Spec, chunk: list[tuple[int, dict]]) -> dict[int, dict[str, Any]]:
    """Rows of the chunk's runs that the batched loop completes, by run index; the others are left out.

    Runs sharing a compiled loop and a horizon go B at a time through one batched loop
    (:mod:`hysfuzz.simulation.batched`); a run that fails, is flagged or cannot be set up is left to the
    per-run path (:func:`run_one`), which reports or reruns it exactly as without batching.
    """
    groups: dict[tuple, tuple[_Template, int, list]] = {}
    for idx, params in chunk:
        t0 = time.perf_counter()
        try:
            s = P.setup(spec.source, spec.controller, params)
            got = _fast_setup(spec, s)
        except Exception:  # the per-run path reports it
            continue
        if got is None:
            continue
        tpl, pvals, X0, N = got
        if not hasattr(tpl, "batched"):
            tpl.batched = _batched.compile_batched(tpl.runner.io, track_from=tpl.runner.diagnostics_from)
        if tpl.batched is None:
            continue
        groups.setdefault((id(tpl), N), (tpl, N, []))[2].append((idx, params, pvals, s, X0, time.perf_counter() - t0))
    jobs = []
    for tpl, N, items in groups.values():
        t = spec.sim.get("dt", 1e-3) * np.arange(N + 1)
        jobs += [(tpl, N, t, items[i : i + tpl.batched.B]) for i in range(0, len(items), tpl.batched.B)]

    def run(job):
        tpl, N, t, batch = job
        t0 = time.perf_counter()
        pv = np.array([b[2] for b in batch], dtype=float).reshape(len(batch), -1)
        _, acc = tpl.batched.run(np.array([b[4] for b in batch]), t, pv if pv.size else None, t_after=spec.after)
        return acc, (time.perf_counter() - t0) / len(batch)

    if spec.threads > 1 and len(jobs) > 1:  # the loop releases the GIL: batches run side by side
        with ThreadPoolExecutor(spec.threads) as pool:
            results = list(pool.map(run, jobs))
    else:
        results = [run(j) for j in jobs]
    rows: dict[int, dict[str, Any]] = {}
    for (tpl, N, _, batch), (acc, share) in zip(jobs, results, strict=True):
        for (idx, params, _, s, _, t_setup), a in zip(batch, acc, strict=True):
            m = _metrics_from_acc(spec, tpl, s, a, N)
            if m is None:
                continue
            rows[idx] = {"run": idx, **params, "status": "ok", "error": "", "resolved": _resolved(spec, s), **m,
                         "wall_s": t_setup + share}
    return rows


def run_one(spec: _Spec, idx: int, params: Mapping[str, Any]) -> tuple[dict[str, Any], SimulationResult | None]:
    """One run: its row (parameters, status, error, metrics, ``resolved``, ``wall_s``) and, with
    ``spec.trajectories``, its result. The one function boundary around a run's execution."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"run": idx, **params, "status": "ok", "error": "", "resolved": ""}
    res = None
    try:
        s = P.setup(spec.source, spec.controller, params)
        row["resolved"] = _resolved(spec, s)
        m = None
        if spec.fast and spec.mode == "sampled" and not spec.trajectories:
            m = _fast_run(spec, s)
        if m is None:
            m, res = _slow_run(spec, s)
        row.update(m)
    except (HysfuzzError, RuntimeError, ValueError, TypeError, ArithmeticError, IndexError) as exc:
        row.update({k: float("nan") for k in METRICS})
        row["status"] = "failed"
        row["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
    row["wall_s"] = time.perf_counter() - t0
    return row, (res if spec.trajectories else None)


_one = run_one  # the name the tests patch


def _scalar_rows(spec: _Spec, chunk: list[tuple[int, dict]]) -> dict[int, dict[str, Any]]:
    """Rows of the chunk's runs that the compiled scalar loop completes, by run index; the others are left out.

    The same steps as :func:`run_one`'s fast path (the construction path, :func:`_fast_setup`, one loop per
    run, :func:`_metrics_from_acc`), in two passes over the chunk: every run is built first, then the loops
    run back to back (measured 0.3 ms a run faster than alternating: the loop's code and data stay in the
    cache). A run that fails, is flagged or cannot be set up is left to :func:`run_one`, which reports or reruns
    it exactly as without this pass. The chunk's builds are held until its loops have run: memory grows with
    the chunk size (at most 100 runs by default), not with the run count. One thread (``spec.threads == 1``).
    """
    ready = []
    for idx, params in chunk:
        t0 = time.perf_counter()
        try:
            s = P.setup(spec.source, spec.controller, params)
            got = _fast_setup(spec, s)
            resolved = _resolved(spec, s) if got is not None else ""
        except Exception:  # the per-run path reports it
            continue
        if got is not None:
            ready.append((idx, params, s, got, resolved, time.perf_counter() - t0))
    grids: dict[int, np.ndarray] = {}
    for _, _, _, (_, _, _, N), _, _ in ready:
        if N not in grids:
            grids[N] = spec.sim.get("dt", 1e-3) * np.arange(N + 1)

    def run(item):
        idx, params, s, (tpl, pvals, X0, N), resolved, t_setup = item
        t0 = time.perf_counter()
        try:
            _, _, acc = tpl.loop.run(X0, grids[N], np.array(pvals), store=False, t_after=spec.after)
            m = _metrics_from_acc(spec, tpl, s, acc, N)
        except Exception:  # the per-run path reports it
            return None
        if m is None:
            return None
        return {"run": idx, **params, "status": "ok", "error": "", "resolved": resolved, **m,
                "wall_s": t_setup + time.perf_counter() - t0}

    rows = [run(item) for item in ready]
    return {r["run"]: r for r in rows if r is not None}


def _run_chunk(spec: _Spec, chunk: list[tuple[int, dict]]) -> list[tuple[dict[str, Any], Any]]:
    """Run a chunk of (index, params): the unit of work sent to an executor (module-level, picklable).

    On the fast path a chunk of several runs goes through :func:`_batched_rows` (the batched loop) or
    :func:`_scalar_rows` (the scalar loop, ``use_batched_loop(False)``, on one thread: a worker process or an
    executor's task); what they leave, and every other chunk, goes run by run through :func:`run_one`.
    """
    fast = spec.fast and spec.mode == "sampled" and not spec.trajectories and len(chunk) > 1
    # the scalar pass on one thread only: with threads, run_one's builds overlap the other threads' loops
    if fast and (spec.batched or spec.threads == 1):
        done = (_batched_rows if spec.batched else _scalar_rows)(spec, chunk)
        if done:
            rest = [c for c in chunk if c[0] not in done]
            out = dict(zip([c[0] for c in rest], _per_run(spec, rest), strict=True))
            return [(done[i], None) if i in done else out[i] for i, _ in chunk]
    return _per_run(spec, chunk)


def _per_run(spec: _Spec, chunk: list[tuple[int, dict]]) -> list[tuple[dict[str, Any], Any]]:
    """The runs of ``chunk`` one by one through :func:`run_one` (on ``spec.threads`` threads)."""
    from . import runner as _self  # late lookup: a patched _one is seen

    if spec.threads > 1 and len(chunk) > 1:
        if spec.mode == "sampled" and not spec.trajectories:  # build the shared loop once, before the threads
            first = _self._one(spec, *chunk[0])
            with ThreadPoolExecutor(spec.threads) as pool:
                return [first, *pool.map(lambda c: _self._one(spec, *c), chunk[1:])]
        with ThreadPoolExecutor(spec.threads) as pool:
            return list(pool.map(lambda c: _self._one(spec, *c), chunk))
    return [_self._one(spec, *c) for c in chunk]
