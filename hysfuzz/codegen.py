r"""Export a controller as C code (CasADi's code generator plus a small wrapper) and prove that it matches.

:func:`export` writes, for any :class:`~hysfuzz.controllers.Controller`:

- ``<name>_casadi.c/.h``: CasADi-generated C of two functions,

  * ``<name>_cs_law``: ``(x, z, r, s) -> u``, the control law (:attr:`Controller.law_function`);
  * ``<name>_cs_step``: ``(z, x, r, m) -> (z_next, u, m_next)``, one sample of the sampled controller
    (:meth:`Controller.step_function`): the uncompensated command ``v = law(x, z, r, 0)``, the direction
    ``s`` of the dead-band detector :meth:`Controller.direction` on v with its memory ``m = [v_ext, s_prev]``,
    ``u = law(x, z, r, s)`` and the adaptive laws integrated over the sample by **explicit Euler**,
    :math:`z_{k+1} = z_k + T_s\,\dot z(x_k, z_k, r_k, s_k)`, exactly the simulator's ``sampled`` mode;

- ``<name>.c/.h``: a readable wrapper with a plain API for embedded use (fixed-size arrays, static work
  arrays, no heap): ``<name>_init``, ``<name>_step``, ``<name>_law``;
- ``main.c``: an example program (closed loop against the scenario's plant when a scenario is given, a
  recorded trajectory read from a file, or a timing loop), ``Makefile``, ``README.md`` (the gcc line),
  ``manifest.json`` (scenario, parameters, versions, work-array sizes);
- with a scenario, ``<name>_plant.c/.h``: the plant and hysteresis over one sample
  (:func:`hysfuzz.simulate.sampled_plant_step`) and the reference, for the example program only.

:func:`verify` compiles the exported code with the system's C compiler, loads it with :mod:`ctypes` and
compares it with the CasADi Functions at random points and, with a scenario, in the closed loop of the
sampled simulation. See ``docs/codegen.md`` for the integration on a microcontroller.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import shutil
import subprocess
import tempfile
import textwrap
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ._validate import positive
from .controllers.base import Controller
from .errors import HysfuzzError, OutputExistsError, ParameterError
from .scenario import Scenario
from .simulation import sampled_plant_step, simulate

__all__ = [
    "export", "verify", "compile_library", "compile_program", "find_compiler", "closed_loop_difference",
    "random_points", "CompiledController", "CompileError", "ExportResult", "VerifyReport", "CFLAGS", "PRECISIONS",
]

#: the flags the generated code must compile cleanly with
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2")
#: floating-point types the exported code can be compiled for (``-Dcasadi_real=float``)
PRECISIONS = ("double", "float")

_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile "
    "while main".split()
)


class CompileError(HysfuzzError):
    """The C compiler failed on the exported code (the message holds its output)."""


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


@dataclass
class VerifyReport:
    """The comparison of the compiled C code with the CasADi Functions (:func:`verify`).

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float"`` (the C type the code was compiled with).
    n_points : int
        Random points compared.
    law_max_abs, step_u_max_abs, step_z_max_abs, step_m_max_abs : float
        Largest absolute difference of u (law), u (step), z_next (step) and m_next (step, the direction memory)
        over the points.
    max_rel : float
        Largest difference relative to ``max(1, |value|)`` over all outputs.
    closed_loop_max_abs : float or None
        Largest absolute difference of the closed-loop signals (x, u, hysteresis output w, z) between the
        sampled simulation and the same loop with the compiled step function (None without a scenario).
    closed_loop_max_rel : float or None
        The same difference relative to ``max(1, |value|)`` (what :attr:`ok` bounds: it stays meaningful when
        the closed loop diverges).
    closed_loop_T : float or None
        Horizon of the closed-loop comparison (s). If the sampled simulation fails before it (the loop diverges),
        the comparison covers the samples before the failure: ``details["closed_loop_status"] == "failed"``.
    invalid_input_ok : bool
        The compiled step function returned its error code, held u and left z unchanged on a NaN measurement.
    tolerance : float
        The bound ``max_rel`` (random points) must stay below for :attr:`ok`.
    closed_loop_tolerance : float
        The bound ``closed_loop_max_rel`` must stay below for :attr:`ok`. It is looser than ``tolerance``:
        the simulator evaluates the step inside one larger CasADi graph (step, plant and reference composed), whose
        rounding can differ from the standalone step in the last bit, and a closed loop amplifies such
        differences over thousands of samples (see ``docs/codegen.md``).
    """

    precision: str
    n_points: int
    law_max_abs: float
    step_u_max_abs: float
    step_z_max_abs: float
    step_m_max_abs: float
    max_rel: float
    closed_loop_max_abs: float | None
    closed_loop_max_rel: float | None
    closed_loop_T: float | None
    invalid_input_ok: bool
    tolerance: float
    closed_loop_tolerance: float = 1e-9
    compiler: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def max_abs(self) -> float:
        """Largest absolute difference at the random points (law and step, all outputs)."""
        return max(self.law_max_abs, self.step_u_max_abs, self.step_z_max_abs, self.step_m_max_abs)

    @property
    def ok(self) -> bool:
        """True when every difference is within :attr:`tolerance` and invalid input is handled."""
        cl = self.closed_loop_max_rel
        return bool(self.max_rel <= self.tolerance and (cl is None or cl <= self.closed_loop_tolerance)
                    and self.invalid_input_ok)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "precision": self.precision, "n_points": self.n_points, "law_max_abs": self.law_max_abs,
            "step_u_max_abs": self.step_u_max_abs, "step_z_max_abs": self.step_z_max_abs,
            "step_m_max_abs": self.step_m_max_abs,
            "max_abs": self.max_abs, "max_rel": self.max_rel, "closed_loop_max_abs": self.closed_loop_max_abs,
            "closed_loop_max_rel": self.closed_loop_max_rel, "closed_loop_T": self.closed_loop_T,
            "closed_loop_status": self.details.get("closed_loop_status"),
            "closed_loop_message": self.details.get("closed_loop_message"),
            "invalid_input_ok": self.invalid_input_ok, "tolerance": self.tolerance,
            "closed_loop_tolerance": self.closed_loop_tolerance, "ok": self.ok, "compiler": self.compiler,
        }

    def lines(self) -> list[str]:
        """Human-readable report lines (what ``hysfuzz codegen --verify`` prints)."""
        out = [
            f"compiled with {self.compiler} ({self.precision})",
            f"random points: {self.n_points}",
            f"max |C - CasADi| law u: {self.law_max_abs:.3e}",
            f"max |C - CasADi| step u: {self.step_u_max_abs:.3e}",
            f"max |C - CasADi| step z_next: {self.step_z_max_abs:.3e}",
            f"max |C - CasADi| step m_next: {self.step_m_max_abs:.3e}",
            f"max relative difference: {self.max_rel:.3e}",
        ]
        if self.closed_loop_max_abs is not None:
            d = self.details
            if d.get("closed_loop_status") == "failed":
                out.append(f"closed loop: the sampled simulation failed at t = {d['closed_loop_t_end']:g} s "
                           f"(before the horizon {self.closed_loop_T:g} s): {d['closed_loop_message']}")
                out.append(f"closed loop compared over the {d['closed_loop_samples']} samples before the failure, "
                           f"the compiled step in the loop diverges the same way")
            out.append(f"closed loop over {d.get('closed_loop_t_end', self.closed_loop_T):g} s, "
                       f"max |C - Python| of x, u, w, z: {self.closed_loop_max_abs:.3e} "
                       f"(relative {self.closed_loop_max_rel:.3e}; y {d.get('closed_loop_max_abs_y', 0.0):.3e}, "
                       f"u {d.get('closed_loop_max_abs_u', 0.0):.3e}, z {d.get('closed_loop_max_abs_z', 0.0):.3e}); "
                       f"samples with another direction s: {d.get('closed_loop_s_mismatch', 0)}")
        out.append(f"invalid measurement (NaN) held u, z and m: {'yes' if self.invalid_input_ok else 'NO'}")
        out.append(f"max difference: {max(self.max_abs, self.closed_loop_max_abs or 0.0):.3e}")
        cl = "" if self.closed_loop_max_rel is None else \
            f", closed loop {self.closed_loop_max_rel:.1e} relative (tolerance {self.closed_loop_tolerance:.1e})"
        out.append(f"{'OK' if self.ok else 'FAILED'}: random points {self.max_rel:.1e} relative "
                   f"(tolerance {self.tolerance:.1e}){cl}")
        return out


# ------------------------------------------------------------------------------------------------------------
def _check_name(name: str) -> str:
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", name) \
            or name in _C_KEYWORDS:
        raise ParameterError(
            f"name must be a C identifier of at most 41 characters that is not a C keyword (got {name!r})"
        )
    return name


def _comment(text: str) -> str:
    """Text safe inside a C block comment."""
    return text.replace("*/", "* /").replace("/*", "/ *")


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


def _c_array(values: np.ndarray, per_line: int = 4) -> str:
    items = [f"{float(v):.17g}" for v in np.asarray(values, dtype=float).ravel()]
    items = [s if any(ch in s for ch in ".eninf") else s + ".0" for s in items]
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n    ".join(rows)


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
        C prefix of the API and the file names (default the controller's name, e.g. ``iafc``).
    scenario : Scenario, optional
        The scenario the controller belongs to: named in the generated files, and its plant (RK4 with
        ``substeps`` steps per sample, hysteresis exact) and reference are exported for ``main.c``'s closed-loop
        demo. Its ``u0`` is the initial held command of ``<name>_init`` and sets the initial direction memory
        ``m = Controller.initial_memory(u0) = [u0, 0]`` (u0 = 0 without a scenario).
    substeps : int
        RK4 steps of the plant per sample in the exported demo plant.
    force : bool
        Write into a non-empty ``out_dir``.

    Returns
    -------
    ExportResult

    Raises
    ------
    ParameterError
        Bad arguments (before anything is written).
    OutputExistsError
        ``out_dir`` has files in it and ``force`` is False.
    """
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a Controller (got {type(controller).__name__})")
    Ts = positive("sample_time", sample_time)
    name = _check_name(controller.name if name is None else name)
    if scenario is not None:
        if not isinstance(scenario, Scenario):
            raise ParameterError(f"scenario must be a Scenario or None (got {type(scenario).__name__})")
        if scenario.plant.n != controller.n:
            raise ParameterError(
                f"controller is designed for order {controller.n} but the scenario's plant has order "
                f"{scenario.plant.n}"
            )
    if not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ParameterError(f"substeps must be a positive integer (got {substeps!r})")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"out_dir must be a directory (got the file {out})")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise OutputExistsError(f"{out} exists and has files in it; pass force=True (CLI: --force) to write into it")

    z0 = controller.check_state(controller.initial_state(), "initial_state()")
    u0 = float(scenario.u0) if scenario is not None else 0.0
    m0 = np.asarray(controller.initial_memory(u0), dtype=float)
    n, nz = controller.n, controller.n_states
    x, z, r, s = (ca.SX.sym("x", n), ca.SX.sym("z", nz), ca.SX.sym("r", n + 1), ca.SX.sym("s"))
    law = ca.Function(f"{name}_cs_law", [x, z, r, s], [controller.law_function(x, z, r, s)],
                      ["x", "z", "r", "s"], ["u"])
    step0 = controller.step_function(Ts)
    mem = ca.SX.sym("m", 2)
    z_next, u, m_next = step0(z, x, r, mem)
    step = ca.Function(f"{name}_cs_step", [z, x, r, mem], [z_next, u, m_next], ["z", "x", "r", "m"],
                       ["z_next", "u", "m_next"])
    sizes: dict[str, Any] = {"law": _work_sizes(law), "step": _work_sizes(step)}
    wr = {k: max(1, sizes["law"][k], sizes["step"][k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    sizes["wrapper"] = wr
    # bytes: state struct (z, m[2], u_prev, two counters) and static arrays (work + z_next and m_next buffers)
    def _bytes(real: int, ptr: int = 4, cint: int = 4, ulong: int = 4) -> dict[str, int]:
        static = wr["sz_w"] * real + wr["sz_iw"] * cint + (wr["sz_arg"] + wr["sz_res"]) * ptr + (nz + 2) * real
        state = (nz + 3) * real + 2 * ulong
        return {"static": static, "state": state, "total": static + state}
    sizes["bytes_double_32bit"] = _bytes(8)
    sizes["bytes_float_32bit"] = _bytes(4)
    sizes["bytes_double_64bit"] = _bytes(8, ptr=8, cint=4, ulong=8)

    hv, cv = _version("hysfuzz", "0.1.0"), ca.__version__
    manifest: dict[str, Any] = {
        "generator": f"hysfuzz {hv} (CasADi {cv})",
        "hysfuzz_version": hv, "casadi_version": cv, "name": name, "controller": controller.name,
        "controller_class": type(controller).__name__, "n": n, "n_states": nz, "blocks": dict(controller.blocks),
        "sample_time": Ts, "integration": "explicit Euler of the adaptive laws over one sample",
        "sign_rule": (f"s = direction(v, m): dead-band detector of sgn(du/dt) on v = law(x, z, r, 0) with band "
                      f"{float(controller.direction_band):g} and memory m = [v_ext, s_prev] "
                      f"(hysfuzz.controllers.base.Controller.direction); u = law(x, z, r, s)"),
        "direction_band": float(controller.direction_band), "initial_memory": m0.tolist(),
        "parameters": _jsonable(controller.parameters), "initial_state": z0.tolist(), "u0": u0,
        "scenario": scenario.name if scenario is not None else None,
        "scenario_description": scenario.description if scenario is not None else None,
        "demo_plant": None if scenario is None else {"substeps": int(substeps), "x0": scenario.x0.tolist(),
                                                     "h0": scenario.initial_hysteresis_state().tolist(),
                                                     "T": scenario.T},
        "sizes": sizes,
    }
    banner = _banner(manifest)

    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        # avoid_stack: the intermediates live in the work array w (static in the wrapper), not on the stack
        opts = {"with_header": True, "casadi_int": "int", "avoid_stack": True, "verbose": False}
        cg = ca.CodeGenerator(f"{name}_casadi.c", opts)
        cg.add(law)
        cg.add(step)
        cg.generate(str(tmp) + os.sep)
        _prepend(tmp / f"{name}_casadi.c", banner)
        _prepend(tmp / f"{name}_casadi.h", banner)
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
            _prepend(tmp / f"{name}_plant.c", banner)
            _prepend(tmp / f"{name}_plant.h", banner)
            files += [f"{name}_plant.c", f"{name}_plant.h"]
            sizes["plant"] = {"plant_sample": _work_sizes(pf), "reference": _work_sizes(rf),
                              "nh": scenario.plant.hysteresis.n_states}
        texts = {
            f"{name}.h": _wrapper_h(name, manifest, banner),
            f"{name}.c": _wrapper_c(name, manifest, banner, z0, u0, m0),
            "main.c": _main_c(name, manifest, banner, scenario),
            "Makefile": _makefile(name, scenario is not None),
            "README.md": _readme(name, manifest, scenario is not None),
            "manifest.json": json.dumps(manifest, indent=2) + "\n",
        }
        for fn, text in texts.items():
            (tmp / fn).write_text(text)
        files += list(texts)
        _move_into_place(tmp, out, files)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ExportResult(out_dir=out, name=name, files=files, sizes=sizes, manifest=manifest)


def _move_into_place(tmp: Path, out: Path, files: list[str]) -> None:
    if out.is_dir() and not any(out.iterdir()):
        out.rmdir()
    if not out.exists():
        os.replace(tmp, out)  # one rename: the directory appears complete or not at all
        return
    for fn in files:  # force into a non-empty directory: each file replaced atomically
        os.replace(tmp / fn, out / fn)
    shutil.rmtree(tmp, ignore_errors=True)


_SIG = re.compile(
    r"^(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) \{\n)", re.M)
_RELEASE = re.compile(r"^(CASADI_SYMBOL_EXPORT void \w+_release\(int mem\) \{\n)", re.M)


def _prepend(path: Path, banner: str) -> None:
    """Add the banner; in .c files mark the arguments CasADi may leave unused (clean under -Wextra -Werror)."""
    text = path.read_text()
    if path.suffix == ".c":
        text = _SIG.sub(r"\1  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n", text)
        text = _RELEASE.sub(r"\1  (void)mem;\n", text)
    path.write_text(banner + text)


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
    ]
    wrapped = [w for line in lines for w in textwrap.wrap(_comment(line), 110, subsequent_indent="    ",
                                                        break_long_words=False, break_on_hyphens=False)]
    body = "\n".join(" * " + w for w in wrapped)
    return "/*\n" + body + "\n */\n"


def _wrapper_h(name: str, m: dict[str, Any], banner: str) -> str:
    N = name.upper()
    n, nz = m["n"], m["n_states"]
    blocks = "\n".join(
        f" *   z[{i}..{i + size - 1}]: {blk}" for blk, size, i in _block_offsets(m["blocks"])
    )
    return f"""{banner}#ifndef {N}_H
#define {N}_H

/* Plain C99 API of the exported controller: fixed-size arrays, no heap.
 *
 * Call {name}_init() once, then {name}_step() every {N}_TS seconds with the measured state x and the
 * reference r = [y_m, y_m', ..., y_m^(n)]; apply the returned u until the next call.
 *
 * Controller state (adaptive parameters), {nz} values:
{_comment(blocks)}
 *
 * Direction memory m = [v_ext, s_prev], 2 values: sgn(du/dt) is estimated by a dead-band detector (band
 * {m['direction_band']:g}) on the uncompensated command v = law(x, z, r, 0); v_ext is the running extreme of v in
 * the current direction s_prev (+1, -1, or 0 before v has moved); see hysfuzz/controllers/base.py.
 *
 * Not reentrant: the work arrays are static, so call the functions of one controller from one context.
 * Precision: casadi_real (double unless compiled with -Dcasadi_real=float).
 */

#ifndef casadi_real
#define casadi_real double
#endif

#ifdef __cplusplus
extern "C" {{
#endif

typedef casadi_real {name}_real;

#define {N}_N {n}          /* plant order: x has {N}_N values, r has {N}_N + 1 */
#define {N}_NZ {nz}        /* controller state size */
#define {N}_TS {m['sample_time']:.17g}  /* sample time (s) the step was generated for */

/* return codes of {name}_step and {name}_law */
#define {N}_OK 0
#define {N}_ERR_NULL 1      /* a NULL pointer argument: nothing done */
#define {N}_ERR_INPUT 2     /* x or r not finite (NaN/inf): u and z held */
#define {N}_ERR_OUTPUT 3    /* u or z_next not finite: u and z held */
#define {N}_ERR_EVAL 4      /* the generated function reported an error: u and z held */

typedef struct {{
  {name}_real z[{N}_NZ];   /* controller state z */
  {name}_real m[2];        /* direction memory [v_ext, s_prev] */
  {name}_real u_prev;      /* last command returned (held on a rejected step) */
  unsigned long n_steps;   /* successful steps */
  unsigned long n_rejected; /* steps that returned an error and held u, z and m */
}} {name}_state;

/* Set z to the scenario's initial parameters, m to [u0, 0] (at rest, no direction yet) and u_prev to the
 * scenario's initial input u0; counters to 0. */
void {name}_init({name}_state* st);

/* One sample: from (z, x, r, m) compute u, advance z by one explicit-Euler step of Ts and update m.
 * On success st->z, st->m and st->u_prev are updated, *u is the new command and {N}_OK is returned.
 * On invalid input or a non-finite result, *u = st->u_prev (the held command), z and m are unchanged and an
 * error code is returned. */
int {name}_step({name}_state* st, const {name}_real x[{N}_N], const {name}_real r[{N}_N + 1], {name}_real* u);

/* The control law alone, u = law(x, z, r, s) for a given sgn(du/dt) s in {{-1, 0, 1}}; st is not changed. */
int {name}_law(const {name}_state* st, const {name}_real x[{N}_N], const {name}_real r[{N}_N + 1],
               {name}_real s, {name}_real* u);

/* Bytes of the static work arrays of this module (excluding {name}_state). */
unsigned long {name}_work_bytes(void);

#ifdef __cplusplus
}} /* extern "C" */
#endif

#endif /* {N}_H */
"""


def _block_offsets(blocks: dict[str, int]):
    i = 0
    for blk, size in blocks.items():
        yield blk, size, i
        i += size


def _wrapper_c(name: str, m: dict[str, Any], banner: str, z0: np.ndarray, u0: float, m0: np.ndarray) -> str:
    N = name.upper()
    wr = m["sizes"]["wrapper"]
    return f"""{banner}#include <math.h>
#include <string.h>

#include "{name}_casadi.h"
#include "{name}.h"

/* static work arrays, sized for the larger of the two generated functions (no heap) */
#define {N}_SZ_ARG {wr['sz_arg']}
#define {N}_SZ_RES {wr['sz_res']}
#define {N}_SZ_IW {wr['sz_iw']}
#define {N}_SZ_W {wr['sz_w']}

/* compile-time checks that the arrays are large enough */
typedef char {name}_check_arg[({N}_SZ_ARG >= {name}_cs_step_SZ_ARG && {N}_SZ_ARG >= {name}_cs_law_SZ_ARG) ? 1 : -1];
typedef char {name}_check_res[({N}_SZ_RES >= {name}_cs_step_SZ_RES && {N}_SZ_RES >= {name}_cs_law_SZ_RES) ? 1 : -1];
typedef char {name}_check_iw[({N}_SZ_IW >= {name}_cs_step_SZ_IW && {N}_SZ_IW >= {name}_cs_law_SZ_IW) ? 1 : -1];
typedef char {name}_check_w[({N}_SZ_W >= {name}_cs_step_SZ_W && {N}_SZ_W >= {name}_cs_law_SZ_W) ? 1 : -1];

static const casadi_real* {name}_arg[{N}_SZ_ARG];
static casadi_real* {name}_res[{N}_SZ_RES];
static casadi_int {name}_iw[{N}_SZ_IW];
static casadi_real {name}_w[{N}_SZ_W];
static casadi_real {name}_z_next[{N}_NZ];
static casadi_real {name}_m_next[2];

/* the scenario's initial controller state z(0) */
static const double {name}_z0[{N}_NZ] = {{
    {_c_array(z0)}
}};
static const double {name}_u0 = {u0:.17g};
/* the direction memory at start, Controller.initial_memory(u0) = [v_ext, s_prev] */
static const double {name}_m0[2] = {{ {_c_array(m0)} }};

static int {name}_all_finite(const {name}_real* v, int len) {{
  int i;
  for (i = 0; i < len; ++i) {{
    if (!isfinite(v[i])) return 0;
  }}
  return 1;
}}

void {name}_init({name}_state* st) {{
  int i;
  if (!st) return;
  for (i = 0; i < {N}_NZ; ++i) st->z[i] = ({name}_real){name}_z0[i];
  for (i = 0; i < 2; ++i) st->m[i] = ({name}_real){name}_m0[i];
  st->u_prev = ({name}_real){name}_u0;
  st->n_steps = 0;
  st->n_rejected = 0;
}}

int {name}_step({name}_state* st, const {name}_real x[{N}_N], const {name}_real r[{N}_N + 1], {name}_real* u) {{
  {name}_real u_new = 0;
  if (!st || !x || !r || !u) return {N}_ERR_NULL;
  *u = st->u_prev;  /* the held command, unless the step succeeds */
  if (!{name}_all_finite(x, {N}_N) || !{name}_all_finite(r, {N}_N + 1)) {{
    st->n_rejected++;
    return {N}_ERR_INPUT;
  }}
  {name}_arg[0] = st->z;
  {name}_arg[1] = x;
  {name}_arg[2] = r;
  {name}_arg[3] = st->m;
  {name}_res[0] = {name}_z_next;
  {name}_res[1] = &u_new;
  {name}_res[2] = {name}_m_next;
  if ({name}_cs_step({name}_arg, {name}_res, {name}_iw, {name}_w, 0) != 0) {{
    st->n_rejected++;
    return {N}_ERR_EVAL;
  }}
  if (!isfinite(u_new) || !{name}_all_finite({name}_z_next, {N}_NZ) || !{name}_all_finite({name}_m_next, 2)) {{
    st->n_rejected++;
    return {N}_ERR_OUTPUT;
  }}
  memcpy(st->z, {name}_z_next, sizeof({name}_z_next));
  memcpy(st->m, {name}_m_next, sizeof({name}_m_next));
  st->u_prev = u_new;
  st->n_steps++;
  *u = u_new;
  return {N}_OK;
}}

int {name}_law(const {name}_state* st, const {name}_real x[{N}_N], const {name}_real r[{N}_N + 1],
               {name}_real s, {name}_real* u) {{
  {name}_real u_new = 0;
  if (!st || !x || !r || !u) return {N}_ERR_NULL;
  if (!{name}_all_finite(x, {N}_N) || !{name}_all_finite(r, {N}_N + 1) || !isfinite(s)) return {N}_ERR_INPUT;
  {name}_arg[0] = x;
  {name}_arg[1] = st->z;
  {name}_arg[2] = r;
  {name}_arg[3] = &s;
  {name}_res[0] = &u_new;
  if ({name}_cs_law({name}_arg, {name}_res, {name}_iw, {name}_w, 0) != 0) return {N}_ERR_EVAL;
  if (!isfinite(u_new)) return {N}_ERR_OUTPUT;
  *u = u_new;
  return {N}_OK;
}}

unsigned long {name}_work_bytes(void) {{
  return (unsigned long)(sizeof({name}_arg) + sizeof({name}_res) + sizeof({name}_iw) + sizeof({name}_w)
                         + sizeof({name}_z_next) + sizeof({name}_m_next));
}}
"""


def _main_c(name: str, m: dict[str, Any], banner: str, scenario: Scenario | None) -> str:
    N = name.upper()
    plant = scenario is not None
    nh = scenario.plant.hysteresis.n_states if plant else 0
    inc = f'#include "{name}_plant.h"\n' if plant else ""
    demo = ""
    usage_demo = ""
    if plant:
        x0 = _c_array(scenario.x0)
        h0 = _c_array(scenario.initial_hysteresis_state())
        usage_demo = (f'"  %s [T]            closed loop with the {scenario.name} plant for T s '
                      f'(default {scenario.T:g}), prints t y y_m u\\n"\n')
        demo = f"""
/* closed loop with the exported plant (RK4 per sample, exact hysteresis update) and reference */
static int run_demo(double T) {{
  static const double x0[{N}_N] = {{ {x0} }};
  static const double h0[{nh}] = {{ {h0} }};
  {name}_state st;
  {name}_real x[{N}_N], r[{N}_N + 1], u;
  casadi_real xd[{N}_N], hd[{nh}], xn[{N}_N], hn[{nh}], w, t, up, ud;
  const casadi_real* arg[{name}_plant_sample_SZ_ARG + {name}_reference_SZ_ARG];
  casadi_real* res[{name}_plant_sample_SZ_RES + {name}_reference_SZ_RES];
  casadi_int iw[{name}_plant_sample_SZ_IW + {name}_reference_SZ_IW + 1];
  casadi_real wk[{name}_plant_sample_SZ_W + {name}_reference_SZ_W + 1];
  casadi_real rd[{N}_N + 1];
  long k, steps = (long)(T / {N}_TS + 0.5), every = (long)(0.01 / {N}_TS + 0.5);
  int i, rc;
  if (every < 1) every = 1;
  {name}_init(&st);
  for (i = 0; i < {N}_N; ++i) xd[i] = x0[i];
  for (i = 0; i < {nh}; ++i) hd[i] = h0[i];
  printf("t,y,y_m,u\\n");
  for (k = 0; k <= steps; ++k) {{
    t = k * {N}_TS;
    arg[0] = &t; res[0] = rd;
    {name}_reference(arg, res, iw, wk, 0);
    for (i = 0; i < {N}_N; ++i) x[i] = ({name}_real)xd[i];
    for (i = 0; i <= {N}_N; ++i) r[i] = ({name}_real)rd[i];
    up = st.u_prev;
    rc = {name}_step(&st, x, r, &u);
    if (rc != {N}_OK) fprintf(stderr, "step %ld: error %d, u held\\n", k, rc);
    if (k % every == 0) printf("%.6f,%.9g,%.9g,%.9g\\n", t, xd[0], rd[0], (double)u);
    if (k == steps) break;
    ud = u;
    arg[0] = xd; arg[1] = hd; arg[2] = &up; arg[3] = &ud; arg[4] = &t;
    res[0] = xn; res[1] = hn; res[2] = &w;
    {name}_plant_sample(arg, res, iw, wk, 0);
    for (i = 0; i < {N}_N; ++i) xd[i] = xn[i];
    for (i = 0; i < {nh}; ++i) hd[i] = hn[i];
  }}
  fprintf(stderr, "%lu steps, %lu rejected\\n", st.n_steps, st.n_rejected);
  return 0;
}}
"""
    gcc_line = f"gcc {' '.join(CFLAGS)} -o {name}_demo main.c {name}.c {name}_casadi.c"
    gcc_line += f" {name}_plant.c -lm" if plant else " -lm"
    demo_call = ""
    if plant:
        demo_call = (f"  if (argc == 1 || (argc == 2 && argv[1][0] != '-'))\n"
                     f"    return run_demo(argc == 2 ? atof(argv[1]) : {scenario.T:.17g});")
    return f"""{banner}/* Example program for the exported controller {name}.
 *
 * Build: make   (or: {gcc_line})
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "{name}_casadi.h"
#include "{name}.h"
{inc}
static void usage(const char* prog) {{
  fprintf(stderr,
          "usage:\\n"
          {usage_demo}"  %s --recorded FILE  read rows x1..x{m['n']} r0..r{m['n']} (commas or blanks; - for stdin), "
          "print u per row\\n"
          "  %s --bench N        time N calls of {name}_step\\n"
          "  %s --info           sizes and memory\\n",
          {"prog, " if plant else ""}prog, prog, prog);
}}
{demo}
static int run_recorded(const char* path) {{
  FILE* fh = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
  {name}_state st;
  {name}_real x[{N}_N], r[{N}_N + 1], u;
  double v[2 * {N}_N + 1];
  char line[4096];
  long row = 0;
  int i, rc;
  if (!fh) {{
    fprintf(stderr, "cannot open %s\\n", path);
    return 1;
  }}
  {name}_init(&st);
  while (fgets(line, sizeof line, fh)) {{
    char* p = line;
    char* end;
    for (i = 0; i < 2 * {N}_N + 1; ++i) {{
      while (*p == ',' || *p == ' ' || *p == '\\t') ++p;
      v[i] = strtod(p, &end);
      if (end == p) break;
      p = end;
    }}
    if (i < 2 * {N}_N + 1) continue; /* header or short line */
    for (i = 0; i < {N}_N; ++i) x[i] = ({name}_real)v[i];
    for (i = 0; i <= {N}_N; ++i) r[i] = ({name}_real)v[{N}_N + i];
    rc = {name}_step(&st, x, r, &u);
    printf("%.17g%s\\n", (double)u, rc == {N}_OK ? "" : " held");
    ++row;
  }}
  if (fh != stdin) fclose(fh);
  fprintf(stderr, "%ld rows, %lu rejected\\n", row, st.n_rejected);
  return 0;
}}

static int run_bench(long calls) {{
  {name}_state st;
  {name}_real x[{N}_N], r[{N}_N + 1], u = 0;
  double acc = 0.0, secs;
  long k;
  int i;
  unsigned long rejected = 0;
  clock_t c0, c1;
  {name}_init(&st);
  c0 = clock();
  for (k = 0; k < calls; ++k) {{
    double ph = 1e-3 * (double)(k % 6283);
    for (i = 0; i <= {N}_N; ++i) r[i] = ({name}_real)(0.5 * sin(ph + 1.5707963267948966 * i));
    for (i = 0; i < {N}_N; ++i) x[i] = r[i] + ({name}_real)0.01;
    if ({name}_step(&st, x, r, &u) != {N}_OK) ++rejected;
    acc += (double)u;
    if (k % 1000 == 999) {{  /* keep the parameters near their start: the inputs are not a closed loop */
      {name}_real up = st.u_prev, m0 = st.m[0], m1 = st.m[1];
      {name}_init(&st);
      st.u_prev = up;
      st.m[0] = m0;
      st.m[1] = m1;
    }}
  }}
  c1 = clock();
  secs = (double)(c1 - c0) / CLOCKS_PER_SEC;
  printf("%ld calls of {name}_step in %.3f s: %.1f ns per call (checksum %.6g, rejected %lu)\\n",
         calls, secs, 1e9 * secs / (double)calls, acc, rejected);
  return 0;
}}

int main(int argc, char** argv) {{
  if (argc >= 2 && strcmp(argv[1], "--info") == 0) {{
    printf("n = %d, n_z = %d, Ts = %g s, sizeof(real) = %d, state %d bytes, static work %lu bytes\\n",
           {N}_N, {N}_NZ, {N}_TS, (int)sizeof({name}_real), (int)sizeof({name}_state), {name}_work_bytes());
    return 0;
  }}
  if (argc >= 3 && strcmp(argv[1], "--bench") == 0) return run_bench(atol(argv[2]));
  if (argc >= 3 && strcmp(argv[1], "--recorded") == 0) return run_recorded(argv[2]);
{demo_call}
  usage(argv[0]);
  return 2;
}}
"""


def _makefile(name: str, plant: bool) -> str:
    extra = f" {name}_plant.c" if plant else ""
    return f"""# Generated by hysfuzz codegen. `make` builds the example program, `make lib` a shared library,
# `make float` the example in single precision (casadi_real = float).
CC ?= gcc
CFLAGS ?= {' '.join(CFLAGS)}
SRC = {name}.c {name}_casadi.c
HDR = {name}.h {name}_casadi.h

all: {name}_demo

{name}_demo: main.c $(SRC){extra} $(HDR)
\t$(CC) $(CFLAGS) -o $@ main.c $(SRC){extra} -lm

{name}_demo_float: main.c $(SRC){extra} $(HDR)
\t$(CC) $(CFLAGS) -Dcasadi_real=float -o $@ main.c $(SRC){extra} -lm

float: {name}_demo_float

lib: lib{name}.so

lib{name}.so: $(SRC) $(HDR)
\t$(CC) $(CFLAGS) -fPIC -shared -o $@ $(SRC) -lm

clean:
\trm -f {name}_demo {name}_demo_float lib{name}.so

.PHONY: all float lib clean
"""


def _readme(name: str, m: dict[str, Any], plant: bool) -> str:
    extra = f" {name}_plant.c" if plant else ""
    sz = m["sizes"]
    return f"""# Exported controller `{name}`

Generated by {m['generator']} from scenario `{m['scenario']}`, controller `{m['controller']}`,
Ts = {m['sample_time']:g} s. Parameters and sizes: `manifest.json`.

Build the example program (or run `make`):

    gcc {' '.join(CFLAGS)} -o {name}_demo main.c {name}.c {name}_casadi.c{extra} -lm

Single precision: add `-Dcasadi_real=float`. On a microcontroller compile only `{name}.c` and `{name}_casadi.c`
and call `{name}_init()` once and `{name}_step()` every Ts (see `{name}.h` and hysfuzz's `docs/codegen.md`).

Work arrays of the step function: sz_w = {sz['step']['sz_w']} reals, sz_iw = {sz['step']['sz_iw']},
sz_arg = {sz['step']['sz_arg']}, sz_res = {sz['step']['sz_res']}; static memory of the wrapper
{sz['bytes_double_32bit']['static']} bytes (double, 32-bit pointers), state struct
{sz['bytes_double_32bit']['state']} bytes.
"""


# ------------------------------------------------------------------------------------------------------------
def find_compiler(cc: str | None = None) -> str | None:
    """The C compiler to use: ``cc``, else ``$CC``, else ``gcc``, else ``cc`` (None if none is found)."""
    for cand in ([cc] if cc else []) + [os.environ.get("CC"), "gcc", "cc"]:
        if cand:
            path = shutil.which(cand)
            if path:
                return path
    return None


def _start_cc(args: list[str]) -> tuple[list[str], subprocess.Popen]:
    return args, subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_cc(job: tuple[list[str], subprocess.Popen]) -> None:
    args, proc = job
    output, _ = proc.communicate()
    if proc.returncode != 0:
        raise CompileError(f"{' '.join(args)} failed:\n{output}")


def _check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise ParameterError(f"precision must be one of {PRECISIONS} (got {precision!r})")
    return precision


def _compiler(cc: str | None) -> str:
    comp = find_compiler(cc)
    if comp is None:
        raise CompileError("no C compiler found (set CC or install gcc)")
    return comp


def _flags(precision: str) -> list[str]:
    return [*CFLAGS, "-Dcasadi_real=float"] if _check_precision(precision) == "float" else list(CFLAGS)


def _lib_args(exported: ExportResult, target: Path, precision: str, comp: str) -> list[str]:
    return [comp, *_flags(precision), "-fPIC", "-shared", "-o", str(target), *map(str, exported.sources), "-lm"]


def _program_args(exported: ExportResult, target: Path, precision: str, comp: str) -> list[str]:
    srcs = [exported.out_dir / "main.c", *exported.sources]
    if exported.has_plant:
        srcs.append(exported.out_dir / f"{exported.name}_plant.c")
    return [comp, *_flags(precision), "-o", str(target), *map(str, srcs), "-lm"]


def compile_library(exported: ExportResult, target: str | os.PathLike, *, precision: str = "double",
                    cc: str | None = None) -> Path:
    """Compile the controller's C sources into a shared library with :data:`CFLAGS` (``-fPIC -shared``).

    ``precision="float"`` adds ``-Dcasadi_real=float``. Raises :class:`CompileError` with the compiler's output.
    """
    target = Path(target)
    _wait_cc(_start_cc(_lib_args(exported, target, precision, _compiler(cc))))
    return target


def compile_program(exported: ExportResult, target: str | os.PathLike, *, precision: str = "double",
                    cc: str | None = None) -> Path:
    """Compile the example program ``main.c`` with :data:`CFLAGS` (the gcc line of the generated README)."""
    target = Path(target)
    _wait_cc(_start_cc(_program_args(exported, target, precision, _compiler(cc))))
    return target


class CompiledController:
    """The compiled wrapper loaded with ctypes.

    ``init()``, ``step(x, r)``, ``law(x, r, s)``, and the state: ``z`` (controller state), ``m`` (direction
    memory ``[v_ext, s_prev]``), ``u_prev`` (the held command), ``state.n_steps``, ``state.n_rejected``.
    """

    def __init__(self, library: str | os.PathLike, name: str, n: int, nz: int, precision: str = "double") -> None:
        self.n, self.nz, self.name = n, nz, name
        real = ctypes.c_double if precision == "double" else ctypes.c_float
        self._real = real
        self.dtype = np.float64 if precision == "double" else np.float32

        class State(ctypes.Structure):
            _fields_ = [("z", real * nz), ("m", real * 2), ("u_prev", real), ("n_steps", ctypes.c_ulong),
                        ("n_rejected", ctypes.c_ulong)]

        self._lib = ctypes.CDLL(str(library))
        self.state = State()
        P = ctypes.POINTER(real)
        self._init = getattr(self._lib, f"{name}_init")
        self._init.argtypes, self._init.restype = [ctypes.POINTER(State)], None
        self._step = getattr(self._lib, f"{name}_step")
        self._step.argtypes, self._step.restype = [ctypes.POINTER(State), P, P, P], ctypes.c_int
        self._law = getattr(self._lib, f"{name}_law")
        self._law.argtypes, self._law.restype = [ctypes.POINTER(State), P, P, real, P], ctypes.c_int
        self._work = getattr(self._lib, f"{name}_work_bytes")
        self._work.argtypes, self._work.restype = [], ctypes.c_ulong
        self._u = real()
        self.init()

    def _arr(self, v: Any, size: int) -> Any:
        a = np.asarray(v, dtype=float).ravel()
        return (self._real * size)(*a[:size])

    def init(self) -> None:
        """``<name>_init``: initial parameters and input."""
        self._init(ctypes.byref(self.state))

    @property
    def z(self) -> np.ndarray:
        return np.array(self.state.z[:], dtype=float)

    @z.setter
    def z(self, value: Any) -> None:
        self.state.z[:] = [float(v) for v in np.asarray(value, dtype=float).ravel()]

    @property
    def m(self) -> np.ndarray:
        """The direction memory ``[v_ext, s_prev]``."""
        return np.array(self.state.m[:], dtype=float)

    @m.setter
    def m(self, value: Any) -> None:
        self.state.m[:] = [float(v) for v in np.asarray(value, dtype=float).ravel()]

    @property
    def u_prev(self) -> float:
        return float(self.state.u_prev)

    @u_prev.setter
    def u_prev(self, value: float) -> None:
        self.state.u_prev = float(value)

    @property
    def work_bytes(self) -> int:
        return int(self._work())

    def step(self, x: Any, r: Any) -> tuple[int, float]:
        """``<name>_step``: (return code, u); the state advances on success."""
        rc = self._step(ctypes.byref(self.state), self._arr(x, self.n), self._arr(r, self.n + 1),
                        ctypes.byref(self._u))
        return int(rc), float(self._u.value)

    def law(self, x: Any, r: Any, s: float) -> tuple[int, float]:
        """``<name>_law``: (return code, u) for a given s."""
        self._u.value = float("nan")
        rc = self._law(ctypes.byref(self.state), self._arr(x, self.n), self._arr(r, self.n + 1), float(s),
                       ctypes.byref(self._u))
        return int(rc), float(self._u.value)


def random_points(controller: Controller, n_points: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Random inputs for the comparison.

    x, r in [-2, 2]; z = z0 + U(-1, 1)(1 + |z0|); the direction memory m = [v_ext, s_prev] with v_ext in [-5, 5]
    and s_prev in {-1, 0, 1}; s in {-1, 0, 1} for the law alone. Returns arrays of n_points rows.
    """
    rng = np.random.default_rng(seed)
    n, nz = controller.n, controller.n_states
    z0 = np.asarray(controller.initial_state(), dtype=float)
    return {
        "x": rng.uniform(-2, 2, (n_points, n)), "r": rng.uniform(-2, 2, (n_points, n + 1)),
        "z": z0 + rng.uniform(-1, 1, (n_points, nz)) * (1 + np.abs(z0)),
        "m": np.column_stack([rng.uniform(-5, 5, n_points), rng.choice([-1.0, 0.0, 1.0], n_points)]),
        "s": rng.choice([-1.0, 0.0, 1.0], n_points),
    }


def verify(
    controller: Controller,
    exported: ExportResult,
    *,
    scenario: Scenario | None = None,
    n_points: int = 1000,
    seed: int = 0,
    T: float | None = None,
    precision: str = "double",
    tolerance: float | None = None,
    closed_loop_tolerance: float | None = None,
    build_dir: str | os.PathLike | None = None,
    cc: str | None = None,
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
        and hysteresis by :func:`hysfuzz.simulate.sampled_plant_step`) and compare the whole trajectory with
        :func:`hysfuzz.simulate` in ``sampled`` mode (:func:`closed_loop_difference`; if the simulation fails
        because the loop diverges, over the samples before the failure, reported as such).
    n_points : int
        Random points (:func:`random_points`) at which law and step are compared.
    seed : int
        Seed of the random points.
    T : float, optional
        Closed-loop horizon (s), default ``scenario.T``.
    precision : {"double", "float"}
        Compile with ``casadi_real`` = this type.
    tolerance : float, optional
        Bound on the relative difference at the random points for :attr:`VerifyReport.ok`; default 1e-12
        (double) or 1e-3 (float).
    closed_loop_tolerance : float, optional
        Bound on the relative closed-loop difference; default 1e-9 (double) or 1e-3 (float).
    build_dir : path, optional
        Where to compile (default a temporary directory, removed afterwards).
    cc : str, optional
        Compiler (default ``$CC``, ``gcc`` or ``cc``).
    """
    _check_precision(precision)
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a Controller (got {type(controller).__name__})")
    if not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise ParameterError(f"n_points must be a positive integer (got {n_points!r})")
    m = exported.manifest
    if controller.n_states != m["n_states"] or controller.n != m["n"]:
        raise ParameterError("controller does not match the exported code (different n or state size)")
    tol = (1e-12 if precision == "double" else 1e-3) if tolerance is None else positive("tolerance", tolerance)
    cl_tol = ((1e-9 if precision == "double" else 1e-3) if closed_loop_tolerance is None
              else positive("closed_loop_tolerance", closed_loop_tolerance))
    comp = _compiler(cc)
    own = build_dir is None
    bdir = Path(tempfile.mkdtemp(prefix="hysfuzz-verify-")) if own else Path(build_dir)
    bdir.mkdir(parents=True, exist_ok=True)
    try:
        lib_path, prog_path = bdir / f"lib{exported.name}_{precision}.so", bdir / f"{exported.name}_demo_{precision}"
        jobs = [_start_cc(_lib_args(exported, lib_path, precision, comp)),
                _start_cc(_program_args(exported, prog_path, precision, comp))]  # both compile at once
        for job in jobs:
            _wait_cc(job)
        lib, prog = lib_path, prog_path
        info = subprocess.run([str(prog), "--info"], capture_output=True, text=True, timeout=60)
        if info.returncode != 0:
            raise CompileError(f"the example program failed: {info.stderr.strip()}")
        cc_ctrl = CompiledController(lib, exported.name, controller.n, controller.n_states, precision)
        rep = _compare(controller, exported, cc_ctrl, scenario, int(n_points), seed, T, precision, tol, comp,
                       cl_tol)
        rep.details["program_info"] = info.stdout.strip()
        return rep
    finally:
        if own:
            shutil.rmtree(bdir, ignore_errors=True)


def _compare(ctrl: Controller, exported: ExportResult, c: CompiledController, scenario: Scenario | None,
             n_points: int, seed: int, T: float | None, precision: str, tol: float, comp: str,
             cl_tol: float = 1e-9) -> VerifyReport:
    Ts = float(exported.manifest["sample_time"])
    pts = random_points(ctrl, n_points, seed)
    # inputs rounded to the C type first, so that only the evaluation differs
    cast = {k: v.astype(c.dtype).astype(float) for k, v in pts.items()}
    law_ref = np.asarray(ctrl.law_function.map(n_points)(cast["x"].T, cast["z"].T, cast["r"].T,
                                                         cast["s"].reshape(1, -1))).ravel()
    zn_ref, u_ref, mn_ref = ctrl.step_function(Ts).map(n_points)(cast["z"].T, cast["x"].T, cast["r"].T,
                                                                  cast["m"].T)
    zn_ref, u_ref, mn_ref = np.asarray(zn_ref).T, np.asarray(u_ref).ravel(), np.asarray(mn_ref).T
    law_c = np.empty(n_points)
    u_c = np.empty(n_points)
    zn_c = np.empty((n_points, ctrl.n_states))
    mn_c = np.empty((n_points, 2))
    for i in range(n_points):
        c.z = cast["z"][i]
        rc, law_c[i] = c.law(cast["x"][i], cast["r"][i], cast["s"][i])
        if rc not in (0, 3):
            raise HysfuzzError(f"{exported.name}_law returned {rc} at a finite random point")
        c.m = cast["m"][i]
        rc, u_c[i] = c.step(cast["x"][i], cast["r"][i])
        zn_c[i] = c.z if rc == 0 else np.nan
        mn_c[i] = c.m if rc == 0 else np.nan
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
                        details=details)


def closed_loop_difference(scenario: Scenario, ctrl: Controller, compiled: CompiledController, Ts: float, T: float,
                           manifest: dict[str, Any] | None = None) -> tuple[float, dict[str, Any]]:
    """Run the sampled closed loop with the compiled step in the loop and compare with :func:`simulate`.

    The loop: at each sample t_k, ``(z_{k+1}, u_k, m_{k+1}) = <name>_step(z_k, x_k, r(t_k), m_k)`` in C
    (``m`` the direction memory, started at :meth:`Controller.initial_memory` of the scenario's u0), then
    ``(x_{k+1}, h_{k+1}, w_k) = sampled_plant_step(x_k, h_k, u_{k-1}, u_k, t_k)`` in CasADi, the same map the
    ``sampled`` mode runs (``u_{-1} = u0``). Returns the largest absolute difference of
    ``[x_k, u_k, w_k, z_k]`` over every sample, and details: samples, rejected steps, the largest differences of
    y, u and z, the largest difference relative to ``max(1, |value|)``, the number of samples where the
    direction s_k differs (a discrete signal, compared apart: 0 in double; in float a rounding can move a flip
    of the dead-band detector by a sample), and the status of the Python run.

    If the sampled simulation fails (the closed loop diverges, e.g. the ABC of example 3 at Ts = 1e-3), the
    comparison covers the samples it produced before the failure, ``details["closed_loop_status"]`` is
    ``"failed"`` and ``details["closed_loop_message"]`` is the simulator's message.
    """
    demo = (manifest or {}).get("demo_plant") or {}
    substeps = int(demo.get("substeps", 4))
    # the exported step does not clamp its output yet (#16): compare with the loop without actuator limits
    scenario = scenario.replace(u_max=float("inf"), du_max=float("inf"))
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
    rejected = 0
    for k in range(N):
        z_k, u_prev = compiled.z, compiled.u_prev
        rc, u = compiled.step(x, refs[k])
        rejected += rc != 0
        xn, hn, w = plant(x, h, u_prev, u, res.t[k])
        X[k] = np.concatenate([x, [u, float(w)], z_k, [compiled.m[1]]])
        x, h = np.asarray(xn).ravel(), np.asarray(hn).ravel()
    Xpy = np.column_stack([res.x, res.u, res.omega, res.z, res.s])
    keep = np.all(np.isfinite(Xpy), axis=1)
    s_mismatch = int(np.sum(X[keep, -1] != Xpy[keep, -1]))
    X, Xpy = X[keep, :-1], Xpy[keep, :-1]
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
    }
