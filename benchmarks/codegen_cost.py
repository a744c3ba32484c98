"""Cost of the exported step function (docs/codegen.md): time per call over 10^6 calls in C, work arrays, memory,
and the single-precision error, for every controller of every example.

Run: PYTHONPATH=. python benchmarks/codegen_cost.py [--calls 1000000]
"""

from __future__ import annotations

import argparse
import platform
import re
import subprocess
import tempfile
from pathlib import Path

import hysfuzz
from hysfuzz import codegen

try:
    from _machine import cpu_model  # run as `python benchmarks/codegen_cost.py`: this folder is on sys.path
except ImportError:  # imported from elsewhere
    from benchmarks._machine import cpu_model


def machine() -> str:
    cpu = cpu_model()
    cc = codegen.find_compiler()
    ver = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0] if cc else "none"
    return f"{cpu}, {platform.system()} {platform.machine()}, {ver}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=1_000_000)
    ap.add_argument("--sample-time", type=float, default=1e-3)
    a = ap.parse_args()
    print(f"machine: {machine()}")
    print("| example | controller | n_z | sz_w (step) | sz_iw | sz_arg/sz_res | static + state bytes (double) | "
          "(float) | ns/call double | ns/call float | float max rel (random) | float closed-loop max abs y | "
          "float closed-loop max rel (x, u, w, z) | float closed loop over | float verify |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for ex, fn in hysfuzz.examples.EXAMPLES.items():
        sc = fn()
        for cname, ctrl in sc.controllers.items():
            with tempfile.TemporaryDirectory() as d:
                d = Path(d)
                exports = {prec: codegen.export(ctrl, d / f"gen_{prec}", a.sample_time, scenario=sc, precision=prec)
                           for prec in ("double", "float")}
                res = exports["float"]
                ns = {}
                for prec in ("double", "float"):
                    prog = codegen.compile_program(exports[prec], d / f"demo_{prec}")
                    out = subprocess.run([str(prog), "--bench", str(a.calls)], capture_output=True, text=True,
                                         check=True).stdout
                    ns[prec] = float(re.search(r"([0-9.]+) ns per call", out).group(1))
                rep = codegen.verify(ctrl, res, scenario=sc, n_points=1000)
                st, inst = res.sizes["step"], res.sizes["instance"]
                print(f"| {ex} | {cname} | {ctrl.n_states} | {st['sz_w']} | {st['sz_iw']} | "
                      f"{st['sz_arg']}/{st['sz_res']} | {inst['reals']} reals | "
                      f"{inst['pointers']} pointers | {ns['double']:.0f} | {ns['float']:.0f} | {rep.max_rel:.1e} | "
                      f"{rep.details['closed_loop_max_abs_y']:.1e} | {rep.closed_loop_max_rel:.1e} | "
                      f"{rep.details['closed_loop_t_end']:g} s"
                      f"{' (diverged)' if rep.details['closed_loop_status'] == 'failed' else ''} | "
                      f"{'ok' if rep.ok else 'FAILED'} |")


if __name__ == "__main__":
    main()
