"""Write a controller as C: CasADi's generated code, the wrapper, the example program, Makefile, README, manifest.

See :mod:`hysfuzz.codegen` for what the files hold; the C, Makefile and README text is in ``templates/``
(rendered by :func:`hysfuzz.codegen.render.render`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import textwrap
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._validate import positive
from ..controllers.base import Controller
from ..errors import OutputExistsError, ParameterError
from ..scenario import Scenario
from ..simulation import sampled_plant_step
from .build import CFLAGS
from .render import c_comment, render

__all__ = ["export", "ExportResult"]

_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile "
    "while main".split()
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
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", name) \
            or name in _C_KEYWORDS:
        raise ParameterError(
            f"name must be a C identifier of at most 41 characters that is not a C keyword (got {name!r})"
        )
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
        texts = _texts(name, manifest, banner, z0, u0, m0, scenario)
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
    wrapped = [w for line in lines for w in textwrap.wrap(c_comment(line), 110, subsequent_indent="    ",
                                                        break_long_words=False, break_on_hyphens=False)]
    body = "\n".join(" * " + w for w in wrapped)
    return "/*\n" + body + "\n */\n"


def _texts(name: str, m: dict[str, Any], banner: str, z0: np.ndarray, u0: float, m0: np.ndarray,
           scenario: Scenario | None) -> dict[str, str]:
    """The wrapper, the example program, Makefile, README (templates) and manifest.json, by file name."""
    plant = scenario is not None
    blocks, i = [], 0
    for blk, size in m["blocks"].items():
        blocks.append((blk, i, i + size - 1))
        i += size
    common = {"banner": banner, "name": name, "N": name.upper(), "n": m["n"], "nz": m["n_states"], "m": m,
              "plant": plant, "cflags": " ".join(CFLAGS)}
    demo = {} if not plant else {
        "scenario_name": scenario.name, "T": scenario.T, "nh": scenario.plant.hysteresis.n_states,
        "x0": scenario.x0, "h0": scenario.initial_hysteresis_state(),
    }
    return {
        f"{name}.h": render("wrapper.h", **common, blocks=blocks),
        f"{name}.c": render("wrapper.c", **common, wr=m["sizes"]["wrapper"], z0=z0, u0=u0, m0=m0),
        "main.c": render("main.c", **common, **demo),
        "Makefile": render("Makefile", **common),
        "README.md": render("README.md", **common, sz=m["sizes"]),
        "manifest.json": json.dumps(m, indent=2) + "\n",
    }
