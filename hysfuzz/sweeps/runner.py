"""One sweep run and one chunk of runs: the compiled fast path, the per-run simulate() fallback, the metrics.

:func:`_run_chunk` is the unit of work sent to an executor (module level, picklable).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import re
import time
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import casadi as ca
import numpy as np

from .. import examples
from ..controllers.base import Controller
from ..errors import HysfuzzError, ParameterError
from ..scenario import Scenario
from ..simulation import SimulationResult, simulate
from ..simulation import batched as _batched
from ..simulation.sampled import _Sampled

METRICS = ("mse", "mse_after", "max_abs_e", "max_abs_u")
#: controller attributes that may be CasADi symbols in the compiled fast path (read directly by the laws)
SYMBOLIC_CONTROLLER_ATTRS = ("gamma1", "gamma2", "c", "d", "beta")
_RUNTIME = re.compile(r"^(x0|z0)(\[(\d+)\])?$|^(u0|omega0)$")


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
    #: run the fast path's runs B at a time in the batched loop (hysfuzz.simulation.batched); read in the
    #: parent when the spec is made, so process and Dask workers follow the caller's setting
    batched: bool = dataclasses.field(default_factory=lambda: _batched.batched_loop_setting() is not False)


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


def _fast_setup(spec: _Spec, params: Mapping[str, Any]):
    """(template, parameter values, scenario, controller, X0, N) of one run on the fast path, or None."""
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
    return tpl, pvals, sc, ctrl, X0, N


def _metrics_from_acc(spec: _Spec, tpl: _Template, sc: Scenario, ctrl: Controller, acc: np.ndarray,
                      N: int) -> dict[str, Any]:
    """The metrics of one run from the driver's accumulators; raises _Rerun when the run must be redone."""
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


def _fast_run(spec: _Spec, params: Mapping[str, Any]) -> dict[str, Any] | None:
    """Metrics of one run by the compiled loop, or None when the fast path does not apply."""
    got = _fast_setup(spec, params)
    if got is None:
        return None
    tpl, pvals, sc, ctrl, X0, N = got
    t = spec.sim.get("dt", 1e-3) * np.arange(N + 1)
    _, _, acc = tpl.loop.run(X0, t, np.array(pvals), store=False, t_after=spec.after)
    return _metrics_from_acc(spec, tpl, sc, ctrl, acc, N)


def _batched_rows(spec: _Spec, chunk: list[tuple[int, dict]]) -> dict[int, dict[str, Any]]:
    """Rows of the chunk's runs that the batched loop completes, by run index; the others are left out.

    Runs sharing a compiled loop and a horizon go B at a time through one batched loop
    (:mod:`hysfuzz.simulation.batched`); a run that fails, is flagged or cannot be set up is left to the
    per-run path, which reports or reruns it exactly as without batching.
    """
    groups: dict[tuple, tuple[_Template, Any, list]] = {}
    for idx, params in chunk:
        t0 = time.perf_counter()
        try:
            got = _fast_setup(spec, params)
        except Exception:  # the per-run path reports it
            continue
        if got is None:
            continue
        tpl, pvals, sc, ctrl, X0, N = got
        if not hasattr(tpl, "batched"):
            tpl.batched = _batched.compile_batched(tpl.runner.io)
        if tpl.batched is None:
            continue
        key = (id(tpl), N)
        groups.setdefault(key, (tpl, N, []))[2].append((idx, params, pvals, sc, ctrl, X0, time.perf_counter() - t0))
    rows: dict[int, dict[str, Any]] = {}
    jobs = []
    for tpl, N, items in groups.values():
        t = spec.sim.get("dt", 1e-3) * np.arange(N + 1)
        jobs += [(tpl, N, t, items[i : i + tpl.batched.B]) for i in range(0, len(items), tpl.batched.B)]

    def run(job):
        tpl, N, t, batch = job
        t0 = time.perf_counter()
        P = np.array([b[2] for b in batch], dtype=float).reshape(len(batch), -1)
        _, acc = tpl.batched.run(np.array([b[5] for b in batch]), t, P if P.size else None, t_after=spec.after)
        return acc, (time.perf_counter() - t0) / len(batch)

    if spec.threads > 1 and len(jobs) > 1:  # the loop releases the GIL: batches run side by side
        with ThreadPoolExecutor(spec.threads) as pool:
            results = list(pool.map(run, jobs))
    else:
        results = [run(j) for j in jobs]
    for (tpl, N, _, batch), (acc, share) in zip(jobs, results, strict=True):
        for (idx, params, _, sc, ctrl, _, t_setup), a in zip(batch, acc, strict=True):
            try:
                m = _metrics_from_acc(spec, tpl, sc, ctrl, a, N)
            except _Rerun:
                continue
            rows[idx] = {"run": idx, **params, "status": "ok", "error": "", **m, "wall_s": t_setup + share}
    return rows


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
    if spec.batched and spec.mode == "sampled" and not spec.trajectories and len(chunk) > 1:
        done = _batched_rows(spec, chunk)
        if done:
            rest = [c for c in chunk if c[0] not in done]
            out = dict(zip([c[0] for c in rest], _run_chunk(dataclasses.replace(spec, batched=False), rest),
                           strict=True))
            return [(done[i], None) if i in done else out[i] for i, _ in chunk]
    if spec.threads > 1 and len(chunk) > 1:
        if spec.mode == "sampled" and not spec.trajectories:  # build the shared loop once, before the threads
            _one(spec, *chunk[0])
        with ThreadPoolExecutor(spec.threads) as pool:
            return list(pool.map(lambda c: _one(spec, *c), chunk))
    return [_one(spec, *c) for c in chunk]
