"""Measured figures of a compiled export (#14 item 6): code size, stack, memory, time per step on the host.

:func:`measure` reads them from the objects and the example program :func:`~hysfuzz.codegen.build.compile_both`
built with ``-fstack-usage``: ``size`` of the controller's two objects (text, data, bss), the stack frames of
the call chain ``<name>_step -> <name>_cs_step -> casadi_f1`` (the ``.su`` files; their sum bounds the stack of
one step; the objects are ``-fPIC``, as for the shared library ``verify`` loads), ``sizeof(<name>_t)`` and its
work arrays, and the time per call of ``main.c --bench`` (on the recorded inputs of the export's own closed loop
when it has a plant).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["measure", "object_sizes", "stack_frames"]


def object_sizes(objects: list[Path], size_tool: str = "size") -> dict[str, int] | None:
    """Summed ``text``, ``data``, ``bss`` (bytes) of ``objects`` by ``size`` (Berkeley format), or None."""
    tool = shutil.which(size_tool)
    if tool is None:
        return None
    out = subprocess.run([tool, *map(str, objects)], capture_output=True, text=True, timeout=60)
    if out.returncode != 0:
        return None
    rows = [line.split() for line in out.stdout.splitlines()[1:] if line.strip()]
    return {k: sum(int(r[i]) for r in rows) for i, k in enumerate(("text", "data", "bss"))}


def stack_frames(su_files: list[Path]) -> dict[str, int]:
    """Function name -> stack frame (bytes) from gcc/clang ``-fstack-usage`` files."""
    frames: dict[str, int] = {}
    for su in su_files:
        if not su.exists():
            continue
        for line in su.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) >= 2 and parts[1].strip().isdigit():
                frames[parts[0].rsplit(":", 1)[-1].split("(")[0].strip()] = int(parts[1])
    return frames


def step_stack(frames: dict[str, int], name: str) -> int | None:
    """The frames of the step's call chain summed: the wrapper's step, the CasADi entry, its body ``casadi_f1``
    (when the compiler did not inline it) and the largest helper (``casadi_fmax``...)."""
    chain = [f"{name}_step", f"{name}_cs_step"]
    if not all(c in frames for c in chain):
        return None
    helpers = max((v for k, v in frames.items() if k.startswith(f"{name}_casadi_")), default=0)
    return sum(frames[c] for c in chain) + frames.get("casadi_f1", 0) + helpers


def measure(name: str, build_dir: Path, program: Path, instance_bytes: int, work_bytes: int,
            bench_calls: int = 20000) -> dict[str, Any]:
    """The measured figures (see the module docstring); a figure that cannot be measured here is None."""
    objs = [build_dir / f"{name}.o", build_dir / f"{name}_casadi.o"]
    frames = stack_frames([o.with_suffix(".su") for o in objs])
    ns = None
    out = subprocess.run([str(program), "--bench", str(int(bench_calls))], capture_output=True, text=True,
                         timeout=120)
    m = re.search(r"([0-9.]+) ns per call", out.stdout)
    if out.returncode == 0 and m:
        ns = float(m.group(1))
    return {"host_object_bytes": object_sizes(objs), "host_stack_step_bytes": step_stack(frames, name),
            "host_stack_frames": {k: v for k, v in frames.items()
                                  if k in (f"{name}_step", f"{name}_cs_step", f"{name}_law", f"{name}_cs_law",
                                           "casadi_f0", "casadi_f1") or k.startswith(f"{name}_casadi_fm")},
            "instance_bytes": int(instance_bytes), "work_bytes": int(work_bytes), "ns_per_step": ns,
            "bench_calls": int(bench_calls)}
