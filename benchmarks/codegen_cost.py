"""The measured figures of docs/codegen.md: every controller of every example, exported in double and in float,
verified (random points, the 20-s closed loop), measured (code size, stack, instance memory, time per step on the
host; with the ARM toolchain and QEMU also code size, stack and instructions per step on an emulated Cortex-M4F),
and written as the table between the markers of docs/codegen.md (``--write``), with the processor-in-the-loop
sentence on example 1's float IAFC between its own markers. tests/test_codegen_figures.py fails when the table's
exporter figures (n_z, n_p, sz_w, instance bytes) and a fresh export disagree, and (with the ARM toolchain and
QEMU) when the sentence's numbers and a fresh PIL run disagree.

Run: PYTHONPATH=. python benchmarks/codegen_cost.py [--write docs/codegen.md] [--no-target]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import hysfuzz
from hysfuzz import codegen
from hysfuzz.codegen import pil
from hysfuzz.reproduction._files import replace_block

try:
    from _machine import cpu_model  # run as `python benchmarks/codegen_cost.py`: this folder is on sys.path
except ImportError:  # imported from elsewhere
    from benchmarks._machine import cpu_model

BEGIN, END = "<!-- BEGIN codegen-figures (benchmarks/codegen_cost.py) -->", "<!-- END codegen-figures -->"
HEADER = ("| example | controller | precision | n_z | n_p | sz_w | instance (x86-64) | host code (-fPIC) | "
          "host stack (-fPIC) | host time | M4F code | M4F stack high-water -O2 | M4F stack high-water -Os | "
          "M4F instructions | tracking MSE, C | "
          "tracking MSE, Python | verify |")


def machine() -> str:
    cc = codegen.find_compiler()
    ver = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0] if cc else "none"
    arm = "n/a"
    if pil.pil_missing() is None:
        arm = subprocess.run(["arm-none-eabi-gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
        arm += "; " + subprocess.run(["qemu-system-arm", "--version"], capture_output=True,
                                     text=True).stdout.splitlines()[0]
    return f"{cpu_model()}, {platform.system()} {platform.machine()}, {ver}; target: {arm}"


def load() -> str:
    """The machine's load while the table was measured (the host times depend on it)."""
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min) / {five:.1f} (5 min) on {os.cpu_count()} logical CPUs"


def _b(v: object) -> str:
    return "n/a" if v is None else f"{v} B"


PIL_BEGIN, PIL_END = "<!-- BEGIN pil-figures (benchmarks/codegen_cost.py) -->", "<!-- END pil-figures -->"
#: the export whose processor-in-the-loop comparison the page quotes
PIL_CASE = ("example1", "iafc", "float")


def pil_sentence(p: dict, wall_s: float | None = None) -> str:
    """The page's sentence on example 1's float IAFC on the emulated Cortex-M4F, from ``verify``'s ``pil``
    details (the numbers tests/test_codegen_figures.py recomputes)."""
    took = f"; the whole `verify` run with the target took {wall_s:.0f} s here" if wall_s is not None else ""
    if p["bit_equal"]:
        same = "the target's trajectory equals the host float build's bit for bit"
    else:
        same = (f"the target's y equals the host float build's to {p['max_rel_y']:.1e} (relative), u to "
                f"{p['max_abs_u']:.1e} (largest difference); they are not bit-equal because newlib's and glibc's "
                f"`expf`/`sinf` differ in the last bit (the first difference is at sample {p['first_difference']}), "
                "and the closed loop carries that on")
    return (f"Measured for example 1's float IAFC over 20 s ({p['samples']} samples{took}): {same}.")


def rows(sample_time: float = 1e-3, target: bool = True) -> tuple[list[str], dict | None]:
    """The table's rows, and the PIL details and wall time (s) of :data:`PIL_CASE`'s ``verify`` (None without
    the target)."""
    out, pil_case = [], None
    for ex, fn in hysfuzz.examples.EXAMPLES.items():
        sc = fn()
        for cname, ctrl in sc.controllers.items():
            for prec in codegen.PRECISIONS:
                with tempfile.TemporaryDirectory() as d:
                    res = codegen.export(ctrl, Path(d) / "gen", sample_time, scenario=sc, precision=prec)
                    use_target = target and prec == "float" and pil.pil_missing() is None
                    t0 = time.perf_counter()
                    rep = codegen.verify(ctrl, res, scenario=sc, n_points=1000,
                                         target="cortex-m4f" if use_target else None)
                    if (ex, cname, prec) == PIL_CASE and rep.details.get("pil"):
                        pil_case = {"p": rep.details["pil"], "wall_s": time.perf_counter() - t0}
                    hw_os = pil.stack_high_water(res, sc, Path(d) / "os", sc.T, "-Os") if use_target else None
                me, det = rep.details["measured"], rep.details
                p = det.get("pil") or {}
                ips = p.get("instructions_per_step")
                ok = "OK" if rep.ok else ("FAILED (" + ", ".join(rep.failed_signals or ["did not run to the end"])
                                          + ")")
                out.append(
                    f"| {ex} | {cname} | {prec} | {ctrl.n_states} | {res.sizes['n_params']} | "
                    f"{res.sizes['step']['sz_w']} | {me['instance_bytes']} B | {_b(me['host_object_bytes']['text'])} | "
                    f"{_b(me['host_stack_step_bytes'])} | {me['ns_per_step']:.0f} ns | "
                    f"{_b((p.get('code_bytes') or {}).get('text'))} | {_b(p.get('stack_high_water_bytes'))} | "
                    f"{_b(hw_os)} | "
                    f"{'n/a' if ips is None else f'{ips:.0f}'} | {det['closed_loop_mse_c']:.6e} | "
                    f"{det['closed_loop_mse_python']:.6e} | {ok} |")
    return out, pil_case


def table(sample_time: float = 1e-3, target: bool = True) -> tuple[str, str | None]:
    """The figures table (between its markers on the page) and the PIL sentence (None without the target)."""
    before = load()
    body, pil_case = rows(sample_time, target)
    text = "\n".join([f"Measured on {machine()}, Ts = {sample_time:g} s; a shared machine, {before} when the run "
                      f"started and {load()} when it ended (the host times are slower under load):", "", HEADER,
                      HEADER_RULE, *body])
    return text, (pil_sentence(**pil_case) if pil_case else None)


HEADER_RULE = "|" + "---|" * (HEADER.count("|") - 1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sample-time", type=float, default=1e-3)
    ap.add_argument("--write", default=None, help="replace the table between the markers of this page")
    ap.add_argument("--no-target", action="store_true", help="skip the emulated Cortex-M4F")
    a = ap.parse_args()
    text, pil_text = table(a.sample_time, not a.no_target)
    if a.write:
        page = replace_block(Path(a.write).read_text(), text, BEGIN, END)
        if pil_text is not None:
            page = replace_block(page, pil_text, PIL_BEGIN, PIL_END)
        Path(a.write).write_text(page)
    print(text)
    if pil_text:
        print(pil_text)


if __name__ == "__main__":
    main()
