"""Write a controller as C: CasADi's generated code, the wrapper, the example program, Makefile, README, manifest.

See :mod:`hysfuzz.codegen` for what the files hold; the C, Makefile and README text is in ``templates/``
(rendered by :func:`hysfuzz.codegen.render.render`).
"""

from __future__ import annotations

import json
import math
import os
import re
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._preflight import staged_folder
from .._validate import positive
from ..controllers.base import Controller
from ..controllers.limits import ActuatorLimits
from ..errors import OutputExistsError, ParameterError
from ..scenario import Scenario
from ..simulation import sampled_plant_step
from . import parameters
from .build import CFLAGS, _check_precision
from .postprocess import fix_casadi_source, prefix_casadi_names
from .provenance import provenance
from .render import c_comment, render

__all__ = ["export", "ExportResult", "LIMIT_FIELDS", "RATE_FIELDS"]

#: the actuator limits (hysfuzz.controllers.limits), runtime parameters after the controller's own; rule "limit":
#: > 0, inf (INFINITY in C) for none
LIMIT_FIELDS = [parameters.Field("u_max", 1, "limit", "actuator saturation |u| <= u_max (units of u); INFINITY: none"),
                parameters.Field("du_max", 1, "limit",
                                 "actuator rate limit |du/dt| <= du_max (units of u per s); INFINITY: none")]

#: the call-interval guard of the wrapper (not inputs of the generated functions), after the limits: the relative
#: tolerance of dt against Ts (STATUS_RATE) and the longest dt the step integrates over (beyond: refused, held)
RATE_FIELDS = [parameters.Field("dt_tol", 1, "nonnegative",
                                "relative tolerance of dt against Ts before STATUS_RATE is set", packed=False),
               parameters.Field("dt_max", 1, "dt_max", "longest call interval dt (s) the step integrates over, "
                                "finite, >= Ts; a longer dt is refused (ERR_DT) and u, z, m held", packed=False)]
#: the defaults of :data:`RATE_FIELDS`: dt_tol, and dt_max in units of Ts
DT_TOL_DEFAULT, DT_MAX_TS = 0.5, 4.0

_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile "
    "while _Bool _Complex _Imaginary".split()
)
#: names the generated code, the C library or libm already use: an export under one of them would not link
_RESERVED_NAMES = frozenset(
    "main casadi exp expf exp2 expm1 log log2 log10 log1p logb pow sqrt cbrt hypot sin cos tan asin acos atan "
    "atan2 sinh cosh tanh asinh acosh atanh fabs fmax fmin fmod floor ceil round trunc rint erf erfc tgamma "
    "lgamma copysign nan isnan isinf isfinite signbit fma fdim ldexp frexp modf remainder abs labs div exit "
    "abort malloc calloc realloc free memcpy memset memmove memcmp strlen strcmp strcpy printf fprintf sprintf "
    "snprintf puts putchar fopen fclose fgets strtod atof atoi atol qsort rand srand time clock errno assert "
    "stdin stdout stderr signal raise setjmp longjmp".split()
)


def _version(dist: str, fallback: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return fallback


@dataclass
class ExportResult:
    """What :func:`export` wrote.

    Attributes
    ----------
    out_dir : Path
        The output directory.
    name : str
        The C prefix of the API (``<name>_init``, ``<name>_step``).
    files : list of str
        The files written, relative to ``out_dir``.
    sizes : dict
        Work-array sizes (elements) of each generated function and of the wrapper's static arrays, and the
        memory (bytes) for double precision and 32-bit ``int``/pointers (see ``docs/codegen.md``).
    manifest : dict
        The content of ``manifest.json``.
    """

    out_dir: Path
    name: str
    files: list[str]
    sizes: dict[str, Any]
    manifest: dict[str, Any]

    @property
    def sources(self) -> list[Path]:
        """The controller's C sources (wrapper and CasADi code), without the example program and plant."""
        return [self.out_dir / f"{self.name}.c", self.out_dir / f"{self.name}_casadi.c"]

    @property
    def has_plant(self) -> bool:
        """True when the scenario's plant was exported for the example program."""
        return (self.out_dir / f"{self.name}_plant.c").exists()



# ------------------------------------------------------------------------------------------------------------
def _check_name(name: str) -> str:
    """``name`` as a C prefix, or ParameterError naming the rule it breaks (before anything is written)."""
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", name):
        raise ParameterError(f"name must be a C identifier of at most 41 characters (got {name!r})")
    if name in _C_KEYWORDS:
        raise ParameterError(f"name must not be a C keyword (got {name!r})")
    if name.lower().startswith("casadi") or name in _RESERVED_NAMES:
        raise ParameterError(
            f"name must not be a name the generated code, libc or libm uses (casadi*, exp, sin, main...; "
            f"got {name!r})"
        )
    if name.startswith("__") or re.match(r"_[A-Z]", name):
        raise ParameterError(f"name must not be a reserved C identifier (_X..., __...; got {name!r})")
    return name


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if hasattr(v, "__dataclass_fields__"):
        return {k: _jsonable(getattr(v, k)) for k in v.__dataclass_fields__}
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return str(v)



def _inf_str(v: float) -> float | str:
    """``v``, or the string ``"inf"`` / ``"-inf"`` (manifest.json stays strict JSON)."""
    return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def _work_sizes(f: ca.Function) -> dict[str, int]:
    return {"sz_arg": int(f.sz_arg()), "sz_res": int(f.sz_res()), "sz_iw": int(f.sz_iw()), "sz_w": int(f.sz_w())}


def export(
    controller: Controller,
    out_dir: str | os.PathLike,
    sample_time: float = 1e-3,
    name: str | None = None,
    *,
    scenario: Scenario | None = None,
    substeps: int = 4,
    force: bool = False,
    precision: str = "double",
    invocation: str | None = None,
    u_max: float | None = None,
    du_max: float | None = None,
    before_commit: Callable[[ExportResult], Any] | None = None,
) -> ExportResult:
    """Generate C code of ``controller``'s law and sampled step, a wrapper, an example program and a Makefile.

    Parameters
    ----------
    controller : Controller
        Any controller (``scenario.controller("iafc")``, ``"abc"``); only its interface is used.
    out_dir : path
        Output directory. It must not exist or be empty, unless ``force`` (then the generated files replace
        files of the same name; other files are left alone).
    sample_time : float
        Ts > 0 (s), the period the step function is called with (the Euler step of the adaptive laws).
    name : str, optional
        C prefix of the API and the file names (default ``<scenario>_<controller>``, e.g. ``example1_iafc``, or
        the controller's name without a scenario).
    scenario : Scenario, optional
        The scenario the controller belongs to: named in the generated files, and its plant (RK4 with
        ``substeps`` steps per sample, hysteresis exact) and reference are exported for ``main.c``'s closed-loop
        demo. Its ``u0`` is the initial held command of ``<name>_init`` and sets the initial direction memory
        ``m = Controller.initial_memory(u0) = [u0, 0]`` (u0 = 0 without a scenario).
    substeps : int
        RK4 steps of the plant per sample in the exported demo plant.
    force : bool
        Write into a non-empty ``out_dir``.
    precision : {"double", "float"}
        The C type of every real (``<name>_real``): float writes float literals and calls float libm
        (``expf``...), see ``hysfuzz.codegen.postprocess``.
    invocation : str, optional
        The command line or call recorded in the provenance (the CLI passes its command line); default this
        call, ``hysfuzz.codegen.export(...)``.
    u_max, du_max : float, optional
        The default actuator limits of the exported step (``<name>_params_default.u_max``, ``.du_max``; runtime
        parameters, ``docs/limits.md``): saturation (units of u) and rate limit (units of u per s), > 0,
        ``inf`` for none. Default: the scenario's ``u_max``, ``du_max`` (none without a scenario). The step
        clamps the held value with the same expressions as the ``sampled`` mode
        (:meth:`~hysfuzz.controllers.Controller.limited_step_expressions`), its adaptation rule being the
        scenario's ``adaptation_when_saturated`` (``"applied"`` without a scenario).
    before_commit : callable, optional
        Called with the export while its files are still staged (its ``out_dir`` the staging folder), e.g. to
        compile and verify them (``hysfuzz codegen --verify`` does): if it raises, nothing is written into
        ``out_dir``.

    Returns
    -------
    ExportResult

    Raises
    ------
    ParameterError
        Bad arguments (before anything is written).
    OutputExistsError
        ``out_dir`` has files in it and ``force`` is False.
    OutputLockedError
        Another process is writing ``out_dir``.
    """
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a Controller (got {type(controller).__name__})")
    Ts = positive("sample_time", sample_time)
    real = _check_precision(precision)
    if name is None:
        name = controller.name if scenario is None or not isinstance(scenario, Scenario) else \
            re.sub(r"\W", "_", f"{scenario.name}_{controller.name}")
    name = _check_name(name)
    if scenario is not None:
        if not isinstance(scenario, Scenario):
            raise ParameterError(f"scenario must be a Scenario or None (got {type(scenario).__name__})")
        if scenario.plant.n != controller.n:
            raise ParameterError(
                f"controller is designed for order {controller.n} but the scenario's plant has order "
                f"{scenario.plant.n}"
            )
        if scenario.observer is not None:  # the exported step takes x: it would not be the scenario's loop
            raise ParameterError(f"{scenario.name} has a sensor and an observer (output feedback), which the C "
                                 "export does not carry yet (docs/output-feedback.md): export the scenario without "
                                 "them (scenario.replace(sensor=None, observer=None)) for the state-feedback step")
    if not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ParameterError(f"substeps must be a positive integer (got {substeps!r})")
    limits = ActuatorLimits(  # validated here (> 0 or inf) before anything is written
        (scenario.u_max if scenario is not None else math.inf) if u_max is None else u_max,
        (scenario.du_max if scenario is not None else math.inf) if du_max is None else du_max,
        scenario.adaptation_when_saturated if scenario is not None else "applied")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"out_dir must be a directory (got the file {out})")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise OutputExistsError(f"{out} exists and has files in it; pass force=True to write into it")

    z0 = controller.check_state(controller.initial_state(), "initial_state()")
    u0 = float(scenario.u0) if scenario is not None else 0.0
    m0 = np.asarray(controller.initial_memory(u0), dtype=float)
    n, nz = controller.n, controller.n_states
    x, z, r, s = (ca.SX.sym("x", n), ca.SX.sym("z", nz), ca.SX.sym("r", n + 1), ca.SX.sym("s"))
    flds = parameters.fields(controller)
    nc = int(sum(f.size for f in flds))  # the controller's own parameters, then the limits
    flds = flds + LIMIT_FIELDS + RATE_FIELDS
    defaults = parameters.values(controller, Ts)
    defaults.update(u_max=np.array([limits.u_max]), du_max=np.array([limits.du_max]),
                    dt_tol=np.array([DT_TOL_DEFAULT]), dt_max=np.array([DT_MAX_TS * Ts]))
    p = ca.SX.sym("p", nc + len(LIMIT_FIELDS))
    pc = parameters.parametric(controller, p)  # the controller's own law, its numbers made symbols
    law = ca.Function(f"{name}_cs_law", [x, z, r, s, p], [ca.densify(pc.law(x, z, r, s))],
                      ["x", "z", "r", "s", "p"], ["u"])
    mem, u_prev = ca.SX.sym("m", 2), ca.SX.sym("u_prev")
    # the sampled mode's step under limits (Controller.limited_step_expressions), the limits made symbols; with
    # both limits INFINITY the sampled mode runs the step without limits (Controller.step_expressions: the same
    # numbers to rounding, not bit for bit), so the C selects it then, at run time, and follows either loop exactly
    lim = ActuatorLimits.symbolic(p[nc], p[nc + 1], limits.adaptation)
    z_lim, u_lim, m_next = pc.limited_step_expressions(z, x, r, mem, p[0], lim, u_prev)
    z_free, u_free, _ = pc.step_expressions(z, x, r, mem, p[0])
    none = ca.logic_and(p[nc] == ca.inf, p[nc + 1] == ca.inf)
    z_next, u, m_next = (ca.densify(e) for e in (ca.if_else(none, z_free, z_lim), ca.if_else(none, u_free, u_lim),
                                                 m_next))
    step = ca.Function(f"{name}_cs_step", [z, x, r, mem, u_prev, p], [z_next, u, m_next],
                       ["z", "x", "r", "m", "u_prev", "p"], ["z_next", "u", "m_next"],
                       {"cse": True})  # the two branches share their subexpressions (direction, law, pieces)
    sizes: dict[str, Any] = {"law": _work_sizes(law), "step": _work_sizes(step)}
    wr = {k: max(1, sizes["law"][k], sizes["step"][k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    sizes["wrapper"] = wr
    npar = int(p.numel())
    sizes["n_params"] = npar
    # what <name>_t holds (reals, pointers, ints, 64-bit counters); the measured sizeof is in the verify report
    # z, z_next, m, m_next, u_prev, params (npar packed + the RATE_FIELDS), p, w
    sizes["instance"] = {"reals": 2 * nz + 2 + 2 + 1 + npar + len(RATE_FIELDS) + npar + wr["sz_w"],
                         "pointers": wr["sz_arg"] + wr["sz_res"],
                         "ints": wr["sz_iw"] + 1, "uint64": 3}

    if invocation is None:
        invocation = (f"hysfuzz.codegen.export(<{type(controller).__name__} {controller.name!r}>, {str(out)!r}, "
                      f"sample_time={Ts!r}, name={name!r}, scenario="
                      f"{'<Scenario ' + repr(scenario.name) + '>' if scenario is not None else None}, "
                      f"substeps={int(substeps)}, precision={real!r}, u_max={limits.u_max!r}, "
                      f"du_max={limits.du_max!r})")
    elif not isinstance(invocation, str):
        raise ParameterError(f"invocation must be a string (got {type(invocation).__name__})")
    hv, cv = _version("hysfuzz", "0.1.0"), ca.__version__
    manifest: dict[str, Any] = {
        "generator": f"hysfuzz {hv} (CasADi {cv})",
        "hysfuzz_version": hv, "casadi_version": cv, "name": name, "controller": controller.name,
        "controller_class": type(controller).__name__, "n": n, "n_states": nz, "blocks": dict(controller.blocks),
        "sample_time": Ts, "integration": "explicit Euler of the adaptive laws over one sample",
        "sign_rule": (f"s = direction(v, m): sgn(du/dt) on v = law(x, z, r, 0), s = sat((v - p_prev) / width) "
                      f"with p a play operator of half-width band = {float(controller.direction_band):g}, width "
                      f"{float(controller.direction_width):g} and memory m = [p, s_prev] "
                      f"(hysfuzz.controllers.base.Controller.direction); u = law(x, z, r, s)"),
        "direction_band": float(controller.direction_band), "direction_width": float(controller.direction_width),
        "initial_memory": m0.tolist(),
        "parameters": _jsonable(controller.parameters), "initial_state": z0.tolist(), "u0": u0,
        "scenario": scenario.name if scenario is not None else None,
        "scenario_description": scenario.description if scenario is not None else None,
        "demo_plant": None if scenario is None else {"substeps": int(substeps), "x0": scenario.x0.tolist(),
                                                     "h0": scenario.initial_hysteresis_state().tolist(),
                                                     "T": scenario.T},
        "sizes": sizes, "precision": real, "dt_max_ts": DT_MAX_TS,
        "limits": {"u_max": _inf_str(limits.u_max), "du_max": _inf_str(limits.du_max),
                   "adaptation_when_saturated": limits.adaptation},
        "runtime_parameters": [{"name": f.name, "size": f.size, "vector": f.vector, "rule": f.rule, "doc": f.doc,
                                "packed": f.packed,
                                "default": [_inf_str(v) for v in defaults[f.name].tolist()]} for f in flds],
    }

    # every file is written into a staging folder beside out (hysfuzz._preflight.staged_folder, under a lock) and
    # moved into place when all are written and before_commit has returned: a failure leaves out as it was
    with staged_folder(out, name="out_dir", replace=False) as st:
        tmp = st.folder
        # avoid_stack: the intermediates live in the work array w (static in the wrapper), not on the stack
        opts = {"with_header": True, "casadi_int": "int", "casadi_real": real, "avoid_stack": True,
                "verbose": False}
        cg = ca.CodeGenerator(f"{name}_casadi.c", opts)
        cg.add(law)
        cg.add(step)
        cg.generate(str(tmp) + os.sep)
        files = [f"{name}_casadi.c", f"{name}_casadi.h"]
        if scenario is not None:
            plant = sampled_plant_step(scenario, Ts, int(substeps))
            xs, hs = ca.SX.sym("x", n), ca.SX.sym("h", scenario.plant.hysteresis.n_states)
            a, b, t = ca.SX.sym("u_prev"), ca.SX.sym("u"), ca.SX.sym("t")
            pf = ca.Function(f"{name}_plant_sample", [xs, hs, a, b, t], list(plant(xs, hs, a, b, t)),
                             ["x", "h", "u_prev", "u", "t"], ["x_next", "h_new", "w"])
            rf = ca.Function(f"{name}_reference", [t], [scenario.reference.function(n)(t)], ["t"], ["r"])
            cgp = ca.CodeGenerator(f"{name}_plant.c", opts)
            cgp.add(pf)
            cgp.add(rf)
            cgp.generate(str(tmp) + os.sep)
            files += [f"{name}_plant.c", f"{name}_plant.h"]
            sizes["plant"] = {"plant_sample": _work_sizes(pf), "reference": _work_sizes(rf),
                              "nh": scenario.plant.hysteresis.n_states}
        plant_code = (tmp / f"{name}_plant.c").read_text() if scenario is not None else ""
        manifest["provenance"] = provenance(invocation, scenario, plant_code.replace(name, "<name>"), controller)
        banner = _banner(manifest)
        for fn in files:
            _prepend(tmp / fn, banner, real)
        manifest["deviations"] = _deviations((tmp / f"{name}_casadi.c").read_text())
        texts = _texts(name, manifest, banner, z0, u0, m0, scenario, flds, defaults)
        for fn, text in texts.items():
            (tmp / fn).write_text(text)
        files += list(texts)
        if before_commit is not None:
            before_commit(ExportResult(out_dir=tmp, name=name, files=files, sizes=sizes, manifest=manifest))
    return ExportResult(out_dir=out, name=name, files=files, sizes=sizes, manifest=manifest)


_REAL_EQ = re.compile(r"w\[\d+\](?:==|!=)(?:0\b|w\[\d+\])")


def _deviations(casadi_c: str) -> dict[str, int]:
    """What the deviation record of the generated README counts in the CasADi code: the comparisons of reals
    with == / != (``real_equality``; the truth values CasADi stores as reals, and its equality tests)."""
    return {"real_equality": len(_REAL_EQ.findall(casadi_c))}


def _prepend(path: Path, banner: str, precision: str) -> None:
    """Add the banner; .c files go through :func:`~hysfuzz.codegen.postprocess.fix_casadi_source`, and CasADi's
    own names of every file get the file's prefix (:func:`~hysfuzz.codegen.postprocess.prefix_casadi_names`)."""
    text = path.read_text()
    if path.suffix == ".c":
        text = fix_casadi_source(text, precision, path.with_suffix(".h").name)
    path.write_text(banner + prefix_casadi_names(text, path.stem))


def _banner(m: dict[str, Any]) -> str:
    lines = [
        f"Generated by {m['generator']}; do not edit (re-run hysfuzz codegen instead).",
        f"Scenario: {m['scenario'] or '(none given)'}",
    ]
    if m["scenario_description"]:
        lines.append(f"  {m['scenario_description']}")
    lines += [
        f"Controller: {m['controller']} ({m['controller_class']}), plant order n = {m['n']}, "
        f"state z of {m['n_states']} = " + " + ".join(f"{k}[{v}]" for k, v in m["blocks"].items()),
        f"Sample time Ts = {m['sample_time']:.17g} s; {m['integration']}; {m['sign_rule']}",
        "Parameters: " + json.dumps(m["parameters"], separators=(", ", ": ")),
        f"Actuator limits (defaults of the runtime parameters u_max, du_max; none = inf): u_max = "
        f"{m['limits']['u_max']}, du_max = {m['limits']['du_max']}, adaptation while clamped: "
        f"{m['limits']['adaptation_when_saturated']}",
    ]
    pv = m.get("provenance") or {}
    if pv:
        lines += [
            f"Built by hysfuzz {pv['hysfuzz_version']} (git {pv['git_commit'] or 'n/a: not a checkout'}) with Python "
            f"{pv['python_version']}, numpy {pv['numpy_version']}, CasADi {pv['casadi_version']}; "
            f"{m['precision']} precision",
            f"Call: {pv['invocation']}",
            f"Scenario specification SHA-256: {pv['scenario_sha256'] or 'n/a (no scenario)'}",
        ]
    wrapped = [w for line in lines for w in textwrap.wrap(c_comment(line), 110, subsequent_indent="    ",
                                                        break_long_words=False, break_on_hyphens=False)]
    body = "\n".join(" * " + w for w in wrapped)
    return "/*\n" + body + "\n */\n"


def _texts(name: str, m: dict[str, Any], banner: str, z0: np.ndarray, u0: float, m0: np.ndarray,
           scenario: Scenario | None, flds: list[parameters.Field], defaults: dict[str, np.ndarray]
           ) -> dict[str, str]:
    """The wrapper, the example program, Makefile, README (templates) and manifest.json, by file name."""
    plant = scenario is not None
    blocks, i = [], 0
    for blk, size in m["blocks"].items():
        blocks.append((blk, i, i + size - 1))
        i += size
    common = {"banner": banner, "name": name, "N": name.upper(), "n": m["n"], "nz": m["n_states"], "m": m,
              "plant": plant, "cflags": " ".join(CFLAGS), "real": m["precision"], "fields": flds,
              "np": m["sizes"]["n_params"], "wr": m["sizes"]["wrapper"]}
    demo = {} if not plant else {
        "scenario_name": scenario.name, "T": scenario.T, "nh": scenario.plant.hysteresis.n_states,
        "x0": scenario.x0, "h0": scenario.initial_hysteresis_state(),
    }
    return {
        f"{name}.h": render("wrapper.h", **common, blocks=blocks),
        f"{name}.c": render("wrapper.c", **common, z0=z0, u0=u0, m0=m0, defaults=defaults),
        "main.c": render("main.c", **common, **demo),
        "Makefile": render("Makefile", **common),
        "README.md": render("README.md", **common, sz=m["sizes"]),
        "manifest.json": json.dumps(m, indent=2) + "\n",
    }
