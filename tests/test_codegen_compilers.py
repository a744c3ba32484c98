"""Two compilers, two precisions, one embedded target (#14 items 4-5).

gcc and clang must compile every exported ``.c`` of every controller of every example with
``-std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wshadow -Wdouble-promotion``, in double and in float
(float exports: float literals and float libm, no special flag). The float closed loop must track like the
double one: tracking MSE within 1e-3 relative (the stated tolerance of ``verify`` in float, docs/codegen.md).
"""

from __future__ import annotations

import shutil
import subprocess

import pytest

import hysfuzz
from hysfuzz import codegen

PAIRS = [(ex, c) for ex, fn in hysfuzz.examples.EXAMPLES.items() for c in fn().controllers]
TS = 1e-3


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    out = {}
    for ex, cname in PAIRS:
        sc = hysfuzz.examples.get(ex)
        for prec in codegen.PRECISIONS:
            d = tmp_path_factory.mktemp(f"{ex}_{cname}_{prec}")
            out[(ex, cname, prec)] = codegen.export(sc.controller(cname), d / "gen", TS, scenario=sc, precision=prec)
    return out


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_every_exported_c_compiles_warning_free(exports, compiler):
    found = codegen.find_compilers()
    if compiler not in found:
        pytest.skip(f"{compiler} not installed (clang: apt-get install clang, or pip install ziglang)")
    jobs = []
    for res in exports.values():
        for src in sorted(res.out_dir.glob("*.c")):
            # -fsyntax-only: every flag above is a front-end check (the -O2 builds are in the other codegen tests)
            args = [*found[compiler], *codegen.CFLAGS, "-fsyntax-only", str(src)]
            jobs.append((args, subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)))
    assert len(jobs) == len(PAIRS) * 2 * 4  # wrapper, CasADi code, plant, main.c of each export
    failed = [(args[-1], p.communicate()[0]) for args, p in jobs if p.wait() != 0 or p.returncode != 0]
    assert not failed, failed[0]


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                    reason="arm-none-eabi-gcc not installed (Debian: gcc-arm-none-eabi libnewlib-arm-none-eabi)")
def test_float_export_builds_for_cortex_m4f_without_data(exports, tmp_path):
    res = exports[("example1", "iafc", "float")]
    objs = []
    for src in res.sources:
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(["arm-none-eabi-gcc", *codegen.CFLAGS, *codegen.CORTEX_M4F, "-c", "-o", str(obj), str(src)],
                       check=True, capture_output=True, text=True)
        objs.append(obj)
    rows = subprocess.run(["arm-none-eabi-size", *map(str, objs)], check=True, capture_output=True,
                          text=True).stdout.splitlines()[1:]
    text, data, bss = (sum(int(r.split()[i]) for r in rows) for i in range(3))
    assert 1000 < text < 64_000 and data == 0 and bss == 0
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", *map(str, objs)], capture_output=True, text=True).stdout
    assert "expf" in undefined and " exp\n" not in undefined  # the FPU's float, no soft double


@pytest.mark.parametrize("pair", PAIRS, ids=[f"{e}-{c}" for e, c in PAIRS])
def test_float_closed_loop_tracks_like_double(exports, pair):
    sc = hysfuzz.examples.get(pair[0])
    ctrl = sc.controller(pair[1])
    rep = codegen.verify(ctrl, exports[(*pair, "float")], scenario=sc, n_points=100, T=2.0)
    d = rep.details
    assert rep.precision == "float" and rep.equal, "\n".join(rep.lines())
    # a loop that reaches the actuator bound (the examples' u_max = 10) is judged by its MSE alone: at the bound
    # the command can switch between the limits, and a rounding moves a switch (codegen.verifier._judged)
    judged = {"tracking MSE"} if d["closed_loop_clamped"] else {"y", "tracking MSE"}
    assert d["closed_loop_mse_rel"] <= 1e-3 and set(rep.closed_loop_signals) == judged
    assert d["closed_loop_max_u_c"] <= sc.u_max
    assert rep.max_rel > 1e-9  # really single precision
    # without a bound the ABC diverges on example 3 (in Python too); with the examples' u_max = 10 it does not
    assert rep.ran_to_end is (pair != ("example3", "abc") or sc.limits is not None)
