"""Compile the exported C code with the system's C compiler (the flags every generated file must pass)."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import HysfuzzError, ParameterError

if TYPE_CHECKING:
    from .exporter import ExportResult

__all__ = ["CFLAGS", "PRECISIONS", "CORTEX_M4F", "CompileError", "find_compiler", "find_compilers",
           "compile_library", "compile_program", "compile_both"]

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wshadow", "-Wdouble-promotion",
          "-O2")
"""The flags the generated code must compile cleanly with."""
PRECISIONS = ("double", "float")
"""Floating-point types of an export (``export(..., precision=...)``); the flags are the same for both."""


CORTEX_M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
"""Flags of a Cortex-M4F with its single-precision FPU (arm-none-eabi-gcc; clang adds
``--target=thumbv7em-none-eabihf``)."""


class CompileError(HysfuzzError):
    """The C compiler failed on the exported code (the message holds its output)."""



def find_compiler(cc: str | None = None) -> str | None:
    """The C compiler to use: ``cc``, else ``$CC``, else ``gcc``, else ``cc`` (None if none is found)."""
    for cand in ([cc] if cc else []) + [os.environ.get("CC"), "gcc", "cc"]:
        if cand:
            path = shutil.which(cand)
            if path:
                return path
    return None


def find_compilers() -> dict[str, list[str]]:
    """The host compilers to check the exported code with: ``gcc`` and ``clang`` when installed; clang also from
    the ``ziglang`` wheel (``python -m ziglang cc``) when no clang is installed. Keys "gcc", "clang"."""
    out: dict[str, list[str]] = {}
    gcc = shutil.which("gcc")
    if gcc:
        out["gcc"] = [gcc]
    clang = shutil.which("clang")
    if clang:
        out["clang"] = [clang]
    elif importlib.util.find_spec("ziglang") is not None:
        out["clang"] = [sys.executable, "-m", "ziglang", "cc"]
    return out


def _start_cc(args: list[str]) -> tuple[list[str], subprocess.Popen]:
    try:
        return args, subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    except OSError as exc:  # the compiler itself cannot be started (not executable, vanished, ...)
        raise CompileError(f"cannot run the C compiler {args[0]}: {exc.strerror or exc}") from None


def _output(args: list[str]) -> Path | None:
    """The file a compiler command writes (the argument of ``-o``)."""
    return Path(args[args.index("-o") + 1]) if "-o" in args[:-1] else None


def _wait_cc(job: tuple[list[str], subprocess.Popen]) -> None:
    """Wait for a compilation; CompileError with the compiler's own output and exit status when it failed, or
    when it exited 0 without writing its output file."""
    args, proc = job
    output, _ = proc.communicate()
    said = output.strip() or "(no output)"
    if proc.returncode != 0:
        raise CompileError(f"{' '.join(args)} failed with exit status {proc.returncode}:\n{said}")
    target = _output(args)
    if target is not None and not target.is_file():
        raise CompileError(f"the C compiler {args[0]} exited with status 0 but wrote no {target} "
                           f"(its output: {said})")


def _check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise ParameterError(f"precision must be one of {PRECISIONS} (got {precision!r})")
    return precision


def _compiler(cc: str | None) -> str:
    comp = find_compiler(cc)
    if comp is None:
        raise CompileError("no C compiler found (set CC or install gcc)")
    return comp


def _flags(exported: ExportResult, precision: str | None) -> list[str]:
    have = exported.manifest.get("precision", "double")
    if precision is not None and _check_precision(precision) != have:
        raise ParameterError(f"precision must be the export's ({have!r}; got {precision!r}): export again with "
                             f"precision={precision!r} (CLI: --precision {precision})")
    return list(CFLAGS)


def _lib_args(exported: ExportResult, target: Path, precision: str | None, comp: str) -> list[str]:
    return [comp, *_flags(exported, precision), "-fPIC", "-shared", "-o", str(target), *map(str, exported.sources),
            "-lm"]


def _program_args(exported: ExportResult, target: Path, precision: str | None, comp: str) -> list[str]:
    srcs = [exported.out_dir / "main.c", *exported.sources]
    if exported.has_plant:
        srcs.append(exported.out_dir / f"{exported.name}_plant.c")
    return [comp, *_flags(exported, precision), "-o", str(target), *map(str, srcs), "-lm"]


def compile_library(exported: ExportResult, target: str | os.PathLike, *, precision: str | None = None,
                    cc: str | None = None) -> Path:
    """Compile the controller's C sources into a shared library with :data:`CFLAGS` (``-fPIC -shared``).

    ``precision``, if given, must be the export's. Raises :class:`CompileError` with the compiler's output.
    """
    target = Path(target)
    _wait_cc(_start_cc(_lib_args(exported, target, precision, _compiler(cc))))
    return target


def compile_program(exported: ExportResult, target: str | os.PathLike, *, precision: str | None = None,
                    cc: str | None = None) -> Path:
    """Compile the example program ``main.c`` with :data:`CFLAGS` (the gcc line of the generated README)."""
    target = Path(target)
    _wait_cc(_start_cc(_program_args(exported, target, precision, _compiler(cc))))
    return target



def compile_both(exported: ExportResult, build_dir: str | os.PathLike, *, cc: str | None = None,
                 extra_flags: tuple[str, ...] = ()) -> tuple[Path, Path]:
    """The shared library and the example program, each source compiled once (in parallel) with :data:`CFLAGS`.

    Returns ``(library, program)`` in ``build_dir``; ``extra_flags`` are added to every compilation (e.g.
    ``-fstack-usage``).
    """
    comp = _compiler(cc)
    bdir = Path(build_dir)
    flags = [*_flags(exported, None), *extra_flags]
    srcs = [*exported.sources, exported.out_dir / "main.c"]
    if exported.has_plant:
        srcs.append(exported.out_dir / f"{exported.name}_plant.c")
    objs = [bdir / (src.stem + ".o") for src in srcs]
    jobs = [_start_cc([comp, *flags, "-fPIC", "-c", "-o", str(o), str(src)]) for src, o in zip(srcs, objs, strict=True)]
    for job in jobs:
        _wait_cc(job)
    lib, prog = bdir / f"lib{exported.name}.so", bdir / f"{exported.name}_demo"
    jobs = [_start_cc([comp, "-shared", "-o", str(lib), *map(str, objs[:2]), "-lm"]),
            _start_cc([comp, "-o", str(prog), *map(str, objs), "-lm"])]
    for job in jobs:
        _wait_cc(job)
    return lib, prog
