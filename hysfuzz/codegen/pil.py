"""Processor-in-the-loop on an emulated Cortex-M4F (#14 item 10): the closed loop on QEMU's mps2-an386.

:func:`run_pil` renders the driver (``templates/pil_driver.c``: the closed loop with the exported plant, one
line per sample), a minimal start-up (vector table, .data/.bss, FPU enable, newlib semihosting via rdimon) and a
linker script for mps2-an386; cross-compiles them with ``arm-none-eabi-gcc`` (:data:`~hysfuzz.codegen.CORTEX_M4F`),
runs ``qemu-system-arm -M mps2-an386 -semihosting -icount shift=0``, builds the same driver for the host, and
compares the two trajectories. Instructions per step come from the SysTick ticks of the steps, calibrated by a
loop of known length (2 instructions per iteration) under ``-icount`` (one instruction per virtual ns).

Needs the Debian packages gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HysfuzzError, ParameterError
from .build import CFLAGS, CORTEX_M4F, _compiler
from .measure import object_sizes, stack_frames, step_stack
from .render import render

__all__ = ["TARGETS", "PIL_PACKAGES", "pil_missing", "write_pil", "run_pil", "stack_high_water"]

TARGETS = ("cortex-m4f",)
PIL_PACKAGES = "gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm"
PIL_FILES = ("pil_driver.c", "pil_startup.c", "pil_mps2_an386.ld")
#: the target's u is judged within U_ULPS * eps * S of the host build's (relative to max |u|), S the loop's measured
#: sensitivity (:func:`run_pil`: the relative change of u when the plant is fed u (1 + eps) at every sample, per
#: eps). A target that differs from the host only by rounding (its libm's last bit, of either sign from call to
#: call) stays within what the same loop makes of a one-epsilon bias of one sign at every sample; measured for
#: example 1's float IAFC: 8.1e-5 against S eps = 3.4e-4, and an error of 1e-3 relative in u gives 1.5e-3
U_ULPS = 1.0


def pil_missing() -> str | None:
    """None when the cross compiler, newlib and QEMU are installed, else a sentence naming what is missing."""
    missing = [t for t in ("arm-none-eabi-gcc", "qemu-system-arm") if shutil.which(t) is None]
    if missing:
        return f"{' and '.join(missing)} not found (install the Debian packages {PIL_PACKAGES})"
    return None


def check_target(target: str | None) -> str | None:
    if target is not None and target not in TARGETS:
        raise ParameterError(f"target must be one of {TARGETS} or None (got {target!r})")
    return target


def write_pil(exported: Any, scenario: Any, folder: Path, T: float) -> list[str]:
    """Render the PIL driver, start-up and linker script for ``exported`` into ``folder``; the file names."""
    m = exported.manifest
    ctx = {"banner": "", "name": exported.name, "N": exported.name.upper(), "real": m["precision"], "m": m,
           "cflags": " ".join(CFLAGS), "x0": scenario.x0, "h0": scenario.initial_hysteresis_state(),
           "nh": scenario.plant.hysteresis.n_states, "steps": int(round(T / float(m["sample_time"])))}
    for fn in PIL_FILES:
        (folder / fn).write_text(render(fn, **ctx))
    return list(PIL_FILES)


def _run(args: list[str], timeout: float = 600) -> str:
    out = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    if out.returncode != 0:
        raise HysfuzzError(f"{' '.join(args[:3])} ... failed ({out.returncode}):\n{out.stdout[-2000:]}"
                           f"{out.stderr[-2000:]}")
    return out.stdout


def _trajectory(text: str) -> np.ndarray:
    rows = [line.split() for line in text.splitlines() if line[:1].isdigit()]
    return np.array(rows, dtype=float).reshape(-1, 3)


def _target_run(exported: Any, bdir: Path, opt: str) -> str:
    """Cross-compile the driver, the controller, the plant and the start-up in ``bdir`` (rendered there by
    :func:`write_pil`) with ``opt`` (``-O2``, ``-Os``), link for mps2-an386 and run it on QEMU; its output."""
    name, out = exported.name, exported.out_dir
    srcs = [bdir / "pil_driver.c", out / f"{name}.c", out / f"{name}_casadi.c", out / f"{name}_plant.c",
            bdir / "pil_startup.c"]
    objs = []
    for src in srcs:
        obj = bdir / (src.stem + ".arm.o")
        _run(["arm-none-eabi-gcc", *CFLAGS, opt, *CORTEX_M4F, "-fstack-usage", "-DHYSFUZZ_PIL_TARGET", f"-I{out}",
              "-c", "-o", str(obj), str(src)])
        objs.append(obj)
    elf = bdir / f"{name}_pil.elf"
    _run(["arm-none-eabi-gcc", *CORTEX_M4F, "--specs=rdimon.specs", "-nostartfiles", "-T",
          str(bdir / "pil_mps2_an386.ld"), "-o", str(elf), *map(str, objs), "-lm"])
    return _run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                 "-semihosting-config", "enable=on,target=native", "-icount", "shift=0", "-kernel", str(elf)])


def _high_water(text: str) -> int | None:
    """The steps' stack high-water mark (bytes) the target printed, None if it filled the painted area."""
    row = [line.split() for line in text.splitlines() if line.startswith("stack ")]
    if not row:
        return None
    used, painted = int(row[0][1]), int(row[0][2])
    return used if used < painted else None


def stack_high_water(exported: Any, scenario: Any, build_dir: Path, T: float, opt: str = "-Os") -> int | None:
    """The stack high-water mark (bytes) of the steps of the closed loop over ``T`` on the emulated target, the
    firmware built with ``opt`` (``run_pil`` measures it at ``-O2``): before each step the driver paints the 4 KiB
    below the stack pointer, after it finds the deepest word the step changed."""
    bdir = Path(build_dir) / f"pil{opt}"
    bdir.mkdir(parents=True, exist_ok=True)
    write_pil(exported, scenario, bdir, T)
    return _high_water(_target_run(exported, bdir, opt))


def run_pil(exported: Any, scenario: Any, build_dir: Path, T: float, cc: str | None = None) -> dict[str, Any]:
    """Build and run the closed loop on the emulated Cortex-M4F and on the host; the comparison and figures."""
    why = pil_missing()
    if why:
        raise HysfuzzError(f"processor-in-the-loop needs the ARM toolchain and QEMU: {why}")
    if not exported.has_plant:
        raise ParameterError("processor-in-the-loop needs an export with a scenario (its plant runs on the target)")
    bdir = Path(build_dir) / "pil"
    bdir.mkdir(parents=True, exist_ok=True)
    write_pil(exported, scenario, bdir, T)
    name, out = exported.name, exported.out_dir
    srcs = [bdir / "pil_driver.c", out / f"{name}.c", out / f"{name}_casadi.c", out / f"{name}_plant.c"]
    inc = [f"-I{out}"]
    target = _target_run(exported, bdir, "-O2")
    host_prog, pert_prog = bdir / f"{name}_pil_host", bdir / f"{name}_pil_perturbed"
    eps = float(np.finfo(np.float32 if exported.manifest.get("precision") == "float" else np.float64).eps)
    _run([_compiler(cc), *CFLAGS, *inc, "-o", str(host_prog), *map(str, srcs), "-lm"])
    _run([_compiler(cc), *CFLAGS, *inc, f"-DHYSFUZZ_PIL_PERTURB={eps!r}", "-o", str(pert_prog), *map(str, srcs),
          "-lm"])
    host = _run([str(host_prog)])
    a, b, e = _trajectory(target), _trajectory(host), _trajectory(_run([str(pert_prog)]))
    tick = [line.split() for line in target.splitlines() if line.startswith("ticks ")]
    ipstep = None
    if tick:
        step_ticks, cal_ticks, cal_instr, steps = (float(v) for v in tick[0][1:])
        if cal_ticks > 0:
            ipstep = step_ticks * (cal_instr / cal_ticks) / steps
    same = a.shape == b.shape and a.size > 0
    diff = np.nonzero(np.any(a != b, axis=1))[0] if same else np.array([0])
    rel_y = float(np.max(np.abs(a[:, 1] - b[:, 1]) / np.maximum(1.0, np.abs(b[:, 1])))) if same else float("inf")
    mse_rel = float("inf")
    if same:  # the tracking MSE of either run (y against y_m at t = k Ts), for loops judged by their MSE
        ts = a[:, 0] * float(exported.manifest["sample_time"])
        ym = np.asarray(scenario.reference.function(scenario.plant.n).map(ts.size)(ts.reshape(1, -1)))[0]
        mse_a, mse_b = float(np.mean((a[:, 1] - ym) ** 2)), float(np.mean((b[:, 1] - ym) ** 2))
        mse_rel = abs(mse_a - mse_b) / mse_b if mse_b > 0 else abs(mse_a - mse_b)
    # u sample by sample relative to its scale max |u| of the host run, judged against U_ULPS * eps * S
    u_scale = float(np.max(np.abs(b[:, 2]))) if same and b.size else float("nan")
    rel_u = float(np.max(np.abs(a[:, 2] - b[:, 2]))) / max(u_scale, 1e-30) if same else float("inf")
    sens = (float(np.max(np.abs(e[:, 2] - b[:, 2]))) / max(u_scale, 1e-30) / eps
            if same and e.shape == b.shape else float("inf"))
    return {
        "max_rel_u": rel_u, "u_scale": u_scale, "u_sensitivity": sens, "epsilon": eps,
        "u_tolerance": U_ULPS * eps * max(sens, 1.0),
        "target": "cortex-m4f (qemu-system-arm -M mps2-an386)", "samples": int(a.shape[0]),
        "host_samples": int(b.shape[0]), "bit_equal": bool(same and diff.size == 0),
        "first_difference": int(diff[0]) if diff.size else None, "max_rel_y": rel_y, "mse_rel": mse_rel,
        "max_abs_y": float(np.max(np.abs(a[:, 1] - b[:, 1]))) if same else None,
        "max_abs_u": float(np.max(np.abs(a[:, 2] - b[:, 2]))) if same else None,
        "code_bytes": object_sizes([bdir / f"{name}.arm.o", bdir / f"{name}_casadi.arm.o"], "arm-none-eabi-size"),
        "instructions_per_step": ipstep,
        "stack_high_water_bytes": _high_water(target),
        "stack_frames_step_min": sum(stack_frames([bdir / f"{name}.arm.su", bdir / f"{name}_casadi.arm.su"]).get(f, 0)
                                     for f in (f"{name}_step", f"{name}_cs_step")),
        "stack_step_bytes": step_stack(stack_frames([bdir / f"{name}.arm.su", bdir / f"{name}_casadi.arm.su"]), name),
    }
