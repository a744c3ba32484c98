"""Compare the compiled C code with the CasADi Functions: random points, invalid input and the closed loop."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._validate import positive
from ..controllers.base import Controller
from ..controllers.limits import ActuatorLimits
from ..errors import HysfuzzError, ParameterError
from ..scenario import Scenario
from ..simulation import check_size, sampled_plant_step, simulate
from ..simulation.run import check_horizon
from . import parameters, pil
from .build import CompileError, _check_precision, _compiler, compile_both
from .ctypes_wrapper import CompiledController
from .exporter import ExportResult
from .measure import measure
from .report import VerifyReport

__all__ = ["verify", "verify_folder", "check_verify", "random_points", "closed_loop_difference"]


def random_points(controller: Controller, n_points: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Random inputs for the comparison.

    x, r in [-2, 2]; z = z0 + U(-1, 1)(1 + |z0|); the direction memory m = [p, s_prev] with p within
    2 max(band, 0.05) of the point's uncompensated command v where |v| <= 10 (so that about a quarter of those
    points fall in the detector's boundary layer, the rest on either side), p in [-5, 5] elsewhere (a v of
    random z can be huge, and the layer's slope 1 / width amplifies its rounding: not a difference of the code)
    and s_prev in {-1, 0, 1}; s in {-1, 0, 1} for the law alone; the held value u_prev in [-5, 5] (the rate limit's
    reference). Returns arrays of n_points rows.
    """
    rng = np.random.default_rng(seed)
    n, nz = controller.n, controller.n_states
    z0 = np.asarray(controller.initial_state(), dtype=float)
    x, r = rng.uniform(-2, 2, (n_points, n)), rng.uniform(-2, 2, (n_points, n + 1))
    z = z0 + rng.uniform(-1, 1, (n_points, nz)) * (1 + np.abs(z0))
    xs, zs, rs = ca.SX.sym("x", n), ca.SX.sym("z", nz), ca.SX.sym("r", n + 1)
    vf = ca.Function("v", [xs, zs, rs], [controller.direction_signal(xs, zs, rs)]).map(n_points)
    with np.errstate(all="ignore"):
        v = np.asarray(vf(x.T, z.T, r.T), dtype=float).ravel()
    reach = 2 * max(float(controller.direction_band), 0.05)
    near = np.isfinite(v) & (np.abs(v) <= 10.0)
    p = np.where(near, np.where(near, v, 0.0) + rng.uniform(-reach, reach, n_points), rng.uniform(-5, 5, n_points))
    return {
        "x": x, "r": r, "z": z,
        "m": np.column_stack([p, rng.choice([-1.0, 0.0, 1.0], n_points)]),
        "s": rng.choice([-1.0, 0.0, 1.0], n_points),
        "u_prev": rng.uniform(-5, 5, n_points),
    }


def _limits(scenario: Scenario | None, manifest: dict[str, Any]) -> ActuatorLimits:
    """The limits the C is compared against: the scenario's, or without one the export's defaults."""
    if scenario is not None:
        return ActuatorLimits(scenario.u_max, scenario.du_max, scenario.adaptation_when_saturated)
    lim = manifest.get("limits") or {}
    return ActuatorLimits(float(lim.get("u_max", "inf")), float(lim.get("du_max", "inf")),
                          lim.get("adaptation_when_saturated", "applied"))


def _step_ref(ctrl: Controller, Ts: float, lim: ActuatorLimits, cnt: int, z: np.ndarray, x: np.ndarray,
              r: np.ndarray, m: np.ndarray, u_prev: np.ndarray) -> tuple[Any, Any, Any]:
    """The sampled mode's step (Controller.step_function with the limits) at ``cnt`` points (columns)."""
    if lim.active:
        return ctrl.step_function(Ts, lim).map(cnt)(z, x, r, m, u_prev.reshape(1, -1))
    return ctrl.step_function(Ts).map(cnt)(z, x, r, m)


def check_verify(
    controller: Controller,
    sample_time: float,
    *,
    scenario: Scenario | None = None,
    n_points: int = 1000,
    T: float | None = None,
    precision: str = "double",
    tolerance: float | None = None,
    closed_loop_tolerance: float | None = None,
    cc: str | None = None,
    target: str | None = None,
) -> str:
    """Every check of :func:`verify` that needs no compiled code, so that a caller can run it before exporting.

    Raises ParameterError (a bad argument, a closed-loop horizon shorter than one sample or not a whole number of
    samples, a run too large to hold) or CompileError (no C compiler); returns the compiler's path.
    """
    _check_precision(precision)
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a Controller (got {type(controller).__name__})")
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise ParameterError(f"n_points must be a positive integer (got {n_points!r})")
    Ts = positive("sample_time", sample_time)
    if tolerance is not None:
        positive("tolerance", tolerance)
    if closed_loop_tolerance is not None:
        positive("closed_loop_tolerance", closed_loop_tolerance)
    if scenario is not None:
        if not isinstance(scenario, Scenario):
            raise ParameterError(f"scenario must be a Scenario or None (got {type(scenario).__name__})")
        horizon = float(scenario.T if T is None else positive("T", T))
        if horizon < Ts:
            raise ParameterError(
                f"T (the closed-loop horizon) must be at least one sample time (got T={horizon:g} s, "
                f"sample time {Ts:g} s)"
            )
        check_horizon(horizon, Ts)  # the sampled run's rules (T a whole number of samples), before any export
        check_size(scenario, controller, horizon, Ts)
    elif T is not None:
        positive("T", T)
    if pil.check_target(target) is not None:
        if scenario is None:
            raise ParameterError("target needs a scenario: the plant runs on the target in the closed loop")
        why = pil.pil_missing()
        if why:
            raise CompileError(f"target {target!r} (processor-in-the-loop) needs the ARM toolchain and QEMU: {why}")
    return _compiler(cc)


def verify(
    controller: Controller,
    exported: ExportResult,
    *,
    scenario: Scenario | None = None,
    n_points: int = 1000,
    seed: int = 0,
    T: float | None = None,
    precision: str | None = None,
    tolerance: float | None = None,
    closed_loop_tolerance: float | None = None,
    n_param_sets: int = 8,
    target: str | None = None,
    build_dir: str | os.PathLike | None = None,
    cc: str | None = None,
    record: bool = True,
) -> VerifyReport:
    """Compile the exported code, load it with ctypes and compare it with the CasADi Functions.

    Parameters
    ----------
    controller : Controller
        The controller that was exported (its Functions are the reference).
    exported : ExportResult
        What :func:`export` returned.
    scenario : Scenario, optional
        With a scenario, also run its sampled closed loop over ``T`` with the compiled step in the loop (plant
        and hysteresis by :func:`hysfuzz.simulation.sampled_plant_step`) and compare the whole trajectory with
        :func:`hysfuzz.simulate` in ``sampled`` mode (:func:`closed_loop_difference`; if the simulation fails
        because the loop diverges, over the samples before the failure, reported as such).
    n_points : int
        Random points (:func:`random_points`) at which law and step are compared.
    seed : int
        Seed of the random points.
    T : float, optional
        Closed-loop horizon (s), default ``scenario.T``.
    precision : str, optional
        ``"double"`` or ``"float"``: the export's precision (the default); another one is refused (export again).
    n_param_sets : int
        Parameter sets the random points are spread over: the design's and random ones
        (``hysfuzz.codegen.parameters.random_controllers``), each loaded with ``<name>_set_params`` and
        compared with the Python controller built with the same values.
    tolerance : float, optional
        Bound on the relative difference at the random points for :attr:`VerifyReport.ok`; default 1e-12
        (double) or 1e-3 (float).
    closed_loop_tolerance : float, optional
        Bound on the relative closed-loop difference; default 1e-9 (double) or 1e-3 (float).
    target : str, optional
        ``"cortex-m4f"``: also run the closed loop on the emulated target (``hysfuzz.codegen.pil``) and compare its
        trajectory with the same driver built for the host (``details["pil"]``; its output y is bounded by
        ``closed_loop_tolerance``). None (the default): the host only.
    build_dir : path, optional
        Where to compile (default a temporary directory, removed afterwards).
    cc : str, optional
        Compiler (default ``$CC``, ``gcc`` or ``cc``).
    record : bool
        Write the measured figures into the export's ``manifest.json`` (``"measured"``).
    """
    m = exported.manifest
    if precision is None:
        precision = m.get("precision", "double")
    elif _check_precision(precision) != m.get("precision", "double"):
        raise ParameterError(f"precision must be the export's ({m.get('precision', 'double')!r}; got {precision!r})")
    if isinstance(n_param_sets, bool) or not isinstance(n_param_sets, (int, np.integer)) or n_param_sets < 1:
        raise ParameterError(f"n_param_sets must be a positive integer (got {n_param_sets!r})")
    comp = check_verify(controller, float(m["sample_time"]), scenario=scenario, n_points=n_points, T=T,
                        precision=precision, tolerance=tolerance, closed_loop_tolerance=closed_loop_tolerance, cc=cc,
                        target=target)
    if controller.n_states != m["n_states"] or controller.n != m["n"]:
        raise ParameterError("controller does not match the exported code (different n or state size)")
    tol = (1e-12 if precision == "double" else 1e-3) if tolerance is None else positive("tolerance", tolerance)
    cl_tol = ((1e-9 if precision == "double" else 1e-3) if closed_loop_tolerance is None
              else positive("closed_loop_tolerance", closed_loop_tolerance))
    own = build_dir is None
    bdir = Path(tempfile.mkdtemp(prefix="hysfuzz-verify-")) if own else Path(build_dir)
    bdir.mkdir(parents=True, exist_ok=True)
    try:
        lib, prog = compile_both(exported, bdir, cc=comp, extra_flags=("-fstack-usage",))  # each source once
        try:
            info = subprocess.run([str(prog), "--info"], capture_output=True, text=True, timeout=60)
        except OSError as exc:  # built but not runnable here: say so, not "cannot write"
            raise CompileError(f"cannot run the compiled example program {prog}: {exc.strerror or exc}") from None
        if info.returncode != 0:
            raise CompileError(f"the example program {prog} --info failed with exit status {info.returncode}: "
                               f"{info.stderr.strip() or '(no output)'}")
        cc_ctrl = CompiledController(lib, exported.name, m, precision)
        rep = _compare(controller, exported, cc_ctrl, scenario, int(n_points), seed, T, precision, tol, comp,
                       cl_tol, int(n_param_sets))
        rep.details["program_info"] = info.stdout.strip()
        rep.details["measured"] = measure(exported.name, bdir, prog, cc_ctrl.instance_bytes, cc_ctrl.work_bytes)
        rep.details["measured"]["compiler"] = comp
        if target is not None:
            assert scenario is not None
            rep.details["measured"]["pil"] = rep.details["pil"] = pil.run_pil(
                exported, scenario, bdir, float(scenario.T if T is None else T), cc=comp)
        if record:
            _record(exported, rep.details["measured"])
        return rep
    finally:
        if own:
            shutil.rmtree(bdir, ignore_errors=True)


def verify_folder(folder: str | os.PathLike, *, n_points: int = 1000, T: float | None = None,
                  target: str | None = None, cc: str | None = None) -> VerifyReport:
    """Re-check an existing export folder, possibly edited by hand, against what its ``manifest.json`` says it is.

    The scenario is loaded by the name the manifest records (an example, or the ``FILE.py:FUNCTION`` /
    ``module:FUNCTION`` it was built from) with the manifest's actuator limits, its controller by name; both must
    have the value keys the manifest's provenance records (``scenario_sha256``, ``controller_sha256``), so that
    the folder is compared with the design it was generated from. Then :func:`verify` compiles the folder's
    sources as they are now (random points at the design's and random parameters, the default parameters, the
    closed loop over ``T``, and with ``target`` the processor-in-the-loop run): any behavioural difference says
    FAILED, an edit that leaves the behaviour (a pragma, a section attribute) passes. Nothing in the folder is
    written.

    Raises ParameterError when the folder is not an export (no manifest, a missing source) or its scenario or
    controller cannot be rebuilt as recorded.
    """
    from ..scenario_loader import load_scenario

    path = Path(folder)
    mf = path / "manifest.json"
    if not mf.is_file():
        raise ParameterError(f"--verify-only: {path} is not an export folder (no manifest.json)")
    try:
        m = json.loads(mf.read_text())
        name, spec = m["name"], m["scenario"]
        keys = m["provenance"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ParameterError(f"--verify-only: {mf} is not an export's manifest ({exc})") from None
    missing = [f for f in (f"{name}.c", f"{name}.h", f"{name}_casadi.c", f"{name}_casadi.h", f"{name}_plant.c")
               if not (path / f).is_file()]
    if spec is None or missing:
        raise ParameterError(f"--verify-only: {path} needs an export with a scenario and its sources"
                             + (f" (missing: {', '.join(missing)})" if missing else ""))
    lim = m.get("limits") or {}
    sc = load_scenario(spec)
    sc = sc.replace(u_max=float(lim.get("u_max", sc.u_max)), du_max=float(lim.get("du_max", sc.du_max)))
    ctrl = sc.controller(m["controller"])
    for what, want, got in (("scenario", keys.get("scenario_sha256"), sc.key),
                            ("controller", keys.get("controller_sha256"), ctrl.key)):
        if want != got:
            raise ParameterError(f"--verify-only: the {what} {spec!r}/{m['controller']!r} built here is not the one "
                                 f"{path} was generated from (SHA-256 {got} here, {want} in its manifest)")
    files = sorted(str(f.relative_to(path)) for f in path.iterdir() if f.is_file())
    res = ExportResult(out_dir=path, name=name, files=files, sizes=m["sizes"], manifest=m)
    return verify(ctrl, res, scenario=sc, n_points=n_points, T=T, target=target, cc=cc, record=False)


def _record(exported: ExportResult, measured: dict[str, Any]) -> None:
    """Put the measured figures into the export's manifest (``"measured"``), replacing manifest.json atomically."""
    exported.manifest["measured"] = measured
    path = exported.out_dir / "manifest.json"
    if path.exists():
        tmp = path.with_name(".manifest.json.tmp")
        tmp.write_text(json.dumps(exported.manifest, indent=2) + "\n")
        os.replace(tmp, path)


def _compare(ctrl: Controller, exported: ExportResult, c: CompiledController, scenario: Scenario | None,
             n_points: int, seed: int, T: float | None, precision: str, tol: float, comp: str,
             cl_tol: float = 1e-9, n_param_sets: int = 8) -> VerifyReport:
    Ts = float(exported.manifest["sample_time"])
    pts = random_points(ctrl, n_points, seed)
    # inputs rounded to the C type first, so that only the evaluation differs
    cast = {k: v.astype(c.dtype).astype(float) for k, v in pts.items()}
    # parameter sets: the design's, then random ones built with replace(...) (parameters.random_controllers);
    # point i uses set i % K, loaded into the C instance with <name>_set_params; set 0 with the limits of the
    # reference (the scenario's; the C's defaults must equal them), the others with random finite limits that
    # clamp often at these points (|u_prev| <= 5)
    sets = parameters.random_controllers(ctrl, Ts, min(n_points, n_param_sets), seed)
    ref_lim = _limits(scenario, exported.manifest)
    lrng = np.random.default_rng(seed + 1)
    lims = [ref_lim] + [ActuatorLimits(float(lrng.uniform(0.5, 5.0)), float(lrng.uniform(100.0, 5000.0)),
                                       ref_lim.adaptation) for _ in sets[1:]]
    law_ref = np.empty(n_points)
    u_ref = np.empty(n_points)
    zn_ref = np.empty((n_points, ctrl.n_states))
    mn_ref = np.empty((n_points, 2))
    law_c, u_c = np.empty(n_points), np.empty(n_points)
    zn_c, mn_c = np.empty((n_points, ctrl.n_states)), np.empty((n_points, 2))
    for k, (ck, Tk) in enumerate(sets):
        idx = np.arange(k, n_points, len(sets))
        cnt = idx.size
        law_ref[idx] = np.asarray(ck.law_function.map(cnt)(cast["x"][idx].T, cast["z"][idx].T, cast["r"][idx].T,
                                                            cast["s"][idx].reshape(1, -1))).ravel()
        zr, ur, mr = _step_ref(ck, Tk, lims[k], cnt, cast["z"][idx].T, cast["x"][idx].T, cast["r"][idx].T,
                               cast["m"][idx].T, cast["u_prev"][idx])
        zn_ref[idx], u_ref[idx], mn_ref[idx] = np.asarray(zr).T, np.asarray(ur).ravel(), np.asarray(mr).T
        c.init()  # set 0: the parameters <name>_init sets (params_default), compared below too
        rc = 0 if k == 0 else c.set_params({**parameters.values(ck, Tk), "u_max": lims[k].u_max,
                                            "du_max": lims[k].du_max})
        if rc != 0:
            raise HysfuzzError(f"{exported.name}_set_params refused the parameter set {k} (code {rc})")
        for i in idx:
            c.z = cast["z"][i]
            rc, law_c[i] = c.law(cast["x"][i], cast["r"][i], cast["s"][i])
            if rc not in (0, 3):
                raise HysfuzzError(f"{exported.name}_law returned {rc} at a finite random point")
            c.m = cast["m"][i]
            c.u_prev = cast["u_prev"][i]
            rc, u_c[i] = c.step(cast["x"][i], cast["r"][i])
            zn_c[i] = c.z if rc == 0 else np.nan
            mn_c[i] = c.m if rc == 0 else np.nan
    c.init()
    rate = {f["name"]: float(f["default"][0]) for f in exported.manifest["runtime_parameters"]
            if not f.get("packed", True)}  # the wrapper's own (dt_tol, dt_max): the export's defaults
    want = np.r_[parameters.pack(ctrl, parameters.values(ctrl, Ts)), ref_lim.u_max, ref_lim.du_max,
                 list(rate.values())]
    got = np.concatenate(list(c.params().values()))
    with np.errstate(invalid="ignore"):  # inf - inf: equal limits "none" give 0 below
        pr = float(np.max(np.where(got == want, 0.0, np.abs(got - want) / np.maximum(1.0, np.abs(want)))))
    fin = (np.isfinite(law_ref) & np.isfinite(u_ref) & np.all(np.isfinite(zn_ref), axis=1)
           & np.all(np.isfinite(mn_ref), axis=1))

    def diff(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
        a, b = a[fin], b[fin]
        if a.size == 0:
            return 0.0, 0.0
        d = np.abs(a - b)
        return float(np.max(d)), float(np.max(d / np.maximum(1.0, np.abs(b))))

    la, lr = diff(law_c, law_ref)
    ua, ur = diff(u_c, u_ref)
    za, zr = diff(zn_c, zn_ref)
    ma, mr = diff(mn_c, mn_ref)
    # invalid measurement: NaN in x holds u, z and m and returns the input error code
    c.init()
    c.step(pts["x"][0], pts["r"][0])
    z_before, u_before, m_before = c.z, c.u_prev, c.m
    bad_x = np.array(pts["x"][0], dtype=float)
    bad_x[0] = np.nan
    rc_bad, u_bad = c.step(bad_x, pts["r"][0])
    rc_inf, u_inf = c.step(pts["x"][0], np.r_[np.inf, pts["r"][0][1:]])
    invalid_ok = bool(rc_bad == 2 and rc_inf == 2 and u_bad == u_before and u_inf == u_before
                      and np.array_equal(c.z, z_before) and np.array_equal(c.m, m_before) and c.u_prev == u_before)
    cl, cl_rel, cl_T, details = None, None, None, {"non_finite_points": int(np.sum(~fin))}
    if scenario is not None:
        cl_T = float(scenario.T if T is None else positive("T", T))
        cl, det = closed_loop_difference(scenario, ctrl, c, Ts, cl_T, exported.manifest)
        cl_rel = det["closed_loop_max_rel"]
        details.update(det)
    return VerifyReport(precision=precision, n_points=n_points, law_max_abs=la, step_u_max_abs=ua,
                        step_z_max_abs=za, step_m_max_abs=ma, max_rel=max(lr, ur, zr, mr), closed_loop_max_abs=cl,
                        closed_loop_max_rel=cl_rel, closed_loop_T=cl_T,
                        invalid_input_ok=invalid_ok, tolerance=tol, closed_loop_tolerance=cl_tol, compiler=comp,
                        details=details, signals={"law u": lr, "step u": ur, "step z_next": zr, "step m_next": mr,
                                 "default parameters": pr},
                        closed_loop_signals=_judged(details, precision))


def _judged(details: dict[str, Any], precision: str) -> dict[str, float]:
    """The closed-loop signals :attr:`VerifyReport.ok` bounds: every signal at every sample in double; in float the
    output y and the tracking MSE (a float rounding can move a flip of the direction detector, or of the ABC's
    robust term, by a sample: u then jumps a sample early or late and the velocity with it, while y and the MSE
    stay; the pointwise x, u, w, z are still reported in ``details["closed_loop_pointwise"]``).

    A loop whose input sits on an actuator limit (``details["closed_loop_clamped"] > 0``) is a switching map:
    at the bound the command can jump from one limit to the other between samples (example 2's ABC at
    u_max = 10 does so at almost every sample), and a difference in the last bit moves a switch by a sample, after
    which the two trajectories part (measured there: 2e-16 at 0.22 s, 1e-8 at 0.25 s). Such a loop is judged
    by the lockstep comparison (the Python step at the C's own inputs at every sample, which checks the whole
    step map along the C's trajectory; double only) and by the tracking MSE (``VerifyReport.saturated_mse_tolerance``
    in double); the pointwise trajectory differences are reported in ``details["closed_loop_pointwise"]``."""
    sig = details.pop("closed_loop_signals", {})
    if not sig:
        return sig
    lock = details.get("closed_loop_lockstep") or {}
    if details.get("closed_loop_clamped", 0):
        details["closed_loop_pointwise"] = sig
        if precision == "double":
            return {f"lockstep {k}": v for k, v in lock.items()}
        return {"tracking MSE": details["closed_loop_mse_rel"]}
    if precision == "double":
        return sig
    details["closed_loop_pointwise"] = sig
    return {"y": sig["y"], "tracking MSE": details["closed_loop_mse_rel"]}


def closed_loop_difference(scenario: Scenario, ctrl: Controller, compiled: CompiledController, Ts: float, T: float,
                           manifest: dict[str, Any] | None = None) -> tuple[float, dict[str, Any]]:
    """Run the sampled closed loop with the compiled step in the loop and compare with :func:`simulate`.

    The loop: at each sample t_k, ``(z_{k+1}, u_k, m_{k+1}) = <name>_step(z_k, x_k, r(t_k), m_k)`` in C
    (``m`` the direction memory, started at :meth:`Controller.initial_memory` of the scenario's u0), then
    ``(x_{k+1}, h_{k+1}, w_k) = sampled_plant_step(x_k, h_k, u_{k-1}, u_k, t_k)`` in CasADi, the same map the
    ``sampled`` mode runs (``u_{-1} = u0``). The C step clamps u to its runtime limits (``params.u_max``,
    ``du_max``), :func:`hysfuzz.simulate` to the scenario's (its own bounded loop): an export whose limits differ
    from the scenario's differs here. Returns the largest absolute difference of
    ``[x_k, u_k, w_k, z_k]`` over every sample, and details: samples, rejected steps, the largest differences of
    y, u and z, the largest difference relative to ``max(1, |value|)``, the number of samples where the
    direction s_k differs (a discrete signal, compared apart: 0 in double; in float a rounding can move a flip
    of the dead-band detector by a sample), the status of the Python run, and max |u| of either loop
    (``closed_loop_max_u_c``, ``closed_loop_max_u_python``).

    If the sampled simulation fails (the closed loop diverges, e.g. the ABC of example 3 at Ts = 1e-3), the
    comparison covers the samples it produced before the failure, ``details["closed_loop_status"]`` is
    ``"failed"`` and ``details["closed_loop_message"]`` is the simulator's message.
    """
    demo = (manifest or {}).get("demo_plant") or {}
    substeps = int(demo.get("substeps", 4))
    res = simulate(scenario, ctrl, mode="sampled", T=T, dt=Ts, substeps=substeps, raise_on_failure=False)
    plant = sampled_plant_step(scenario, Ts, substeps)
    N = res.t.size
    refs = np.asarray(scenario.reference.function(ctrl.n).map(N)(res.t.reshape(1, -1))).T
    x = np.asarray(scenario.x0, dtype=float)
    h = np.asarray(scenario.initial_hysteresis_state(), dtype=float)
    compiled.init()
    compiled.u_prev = scenario.u0
    compiled.m = ctrl.initial_memory(scenario.u0)
    nx, nz = x.size, ctrl.n_states
    X = np.full((N, nx + 3 + nz), np.nan)
    # the C step's inputs and outputs at every sample, for the lockstep comparison
    lin = {"z": np.empty((N, nz)), "x": np.empty((N, nx)), "m": np.empty((N, 2)), "u_prev": np.empty(N)}
    lout = {"u": np.empty(N), "z": np.empty((N, nz)), "m": np.empty((N, 2))}
    ok_k = np.zeros(N, dtype=bool)
    rejected = 0
    for k in range(N):
        z_k, u_prev = compiled.z, compiled.u_prev
        lin["z"][k], lin["x"][k], lin["m"][k], lin["u_prev"][k] = z_k, x, compiled.m, u_prev
        rc, u = compiled.step(x, refs[k])
        rejected += rc != 0
        ok_k[k] = rc == 0
        lout["u"][k], lout["z"][k], lout["m"][k] = u, compiled.z, compiled.m
        xn, hn, w = plant(x, h, u_prev, u, res.t[k])
        X[k] = np.concatenate([x, [u, float(w)], z_k, [compiled.m[1]]])
        x, h = np.asarray(xn).ravel(), np.asarray(hn).ravel()
    Xpy = np.column_stack([res.x, res.u, res.omega, res.z, res.s])
    keep = np.all(np.isfinite(Xpy), axis=1)
    e_c = X[keep, 0] - refs[keep, 0]
    e_py = Xpy[keep, 0] - refs[keep, 0]
    mse_c = float(np.mean(e_c**2)) if e_c.size else float("nan")
    mse_py = float(np.mean(e_py**2)) if e_py.size else float("nan")
    s_mismatch = int(np.sum(X[keep, -1] != Xpy[keep, -1]))
    u_c_max = float(np.max(np.abs(X[keep, nx]))) if np.any(keep) else float("nan")
    u_py_max = float(np.max(np.abs(Xpy[keep, nx]))) if np.any(keep) else float("nan")
    X, Xpy = X[keep, :-1], Xpy[keep, :-1]
    # lockstep: the sampled mode's step (Controller.step_function with the scenario's limits) at the C's own inputs
    lim = _limits(scenario, manifest or {})
    use = ok_k & np.all(np.isfinite(lin["z"]), axis=1) & np.all(np.isfinite(lin["x"]), axis=1)
    lock: dict[str, float] = {"u": 0.0, "z_next": 0.0, "m_next": 0.0}
    if np.any(use):
        zr, ur, mr = _step_ref(ctrl, Ts, lim, int(np.sum(use)), lin["z"][use].T, lin["x"][use].T, refs[use].T,
                               lin["m"][use].T, lin["u_prev"][use])
        for nm, ref, got in (("u", np.asarray(ur).ravel(), lout["u"][use]), ("z_next", np.asarray(zr).T,
                                                                              lout["z"][use]),
                             ("m_next", np.asarray(mr).T, lout["m"][use])):
            lock[nm] = float(np.max(np.abs(got - ref) / np.maximum(1.0, np.abs(ref))))
    # samples at which the C's held value sits on a limit (the saturation or the rate limit)
    uc, upc = lout["u"][use], lin["u_prev"][use]
    on_limit = (np.abs(uc) >= lim.u_max * (1 - 1e-12)) | (
        np.abs(uc - upc) >= lim.du_max * Ts * (1 - 1e-12))
    d = np.abs(X - Xpy)
    rel = d / np.maximum(1.0, np.abs(Xpy))

    def worst(a: np.ndarray) -> float:
        return float(np.max(a)) if a.size else 0.0

    return worst(d), {
        "closed_loop_samples": int(N), "closed_loop_rejected": int(rejected),
        "closed_loop_status": res.status, "closed_loop_message": res.message,
        "closed_loop_t_end": float(res.t[-1]),
        "closed_loop_max_abs_y": worst(d[:, 0]), "closed_loop_max_abs_u": worst(d[:, nx]),
        "closed_loop_max_abs_z": worst(d[:, nx + 2 :]), "closed_loop_max_rel": worst(rel),
        "closed_loop_s_mismatch": s_mismatch,
        "closed_loop_max_u_c": u_c_max, "closed_loop_max_u_python": u_py_max,
        "closed_loop_clamped": int(np.sum(on_limit)),
        "closed_loop_lockstep": lock,
        "closed_loop_mse_c": mse_c, "closed_loop_mse_python": mse_py,
        "closed_loop_mse_rel": abs(mse_c - mse_py) / mse_py if mse_py > 0 else abs(mse_c - mse_py),
        "closed_loop_signals": {"y": worst(rel[:, 0]), "x": worst(rel[:, :nx]), "u": worst(rel[:, nx]),
                                "w": worst(rel[:, nx + 1]), "z": worst(rel[:, nx + 2 :])},
    }
