"""Compile the exported C code with the system's C compiler (the flags every generated file must pass)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import HysfuzzError, ParameterError

if TYPE_CHECKING:
    from .exporter import ExportResult

__all__ = ["CFLAGS", "PRECISIONS", "CompileError", "find_compiler", "compile_library", "compile_program"]

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2")
"""The flags the generated code must compile cleanly with."""
PRECISIONS = ("double", "float")
"""Floating-point types the exported code can be compiled for (``-Dcasadi_real=float``)."""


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

