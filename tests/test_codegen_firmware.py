"""The exported C as firmware uses it, round two (#26): the call-interval guard dt_max, a -Wconversion float
client, the public and private fields of the instance.

The state held on a refused sample is compared bit for bit (``memcmp`` in C, the raw bytes through ctypes); the
numbers a good sample gives are the controller's own step (``Controller.step_function``) in Python.
"""

from __future__ import annotations

import ctypes
import math
import re
import subprocess

import numpy as np
import pytest

import hysfuzz
from hysfuzz import codegen

TS = 1e-3


@pytest.fixture(scope="module")
def ex1(compiler, tmp_path_factory):
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    out = {}
    for prec in codegen.PRECISIONS:
        d = tmp_path_factory.mktemp(f"fw_{prec}")
        res = codegen.export(ctrl, d / "gen", TS, scenario=sc, precision=prec)
        out[prec] = (res, codegen.compile_library(res, d / "lib.so", cc=compiler))
    return sc, ctrl, out


def _held(c):
    """The bytes of the state a refused sample must hold: z, m, u_prev and the parameters (params and p)."""
    st, T = c.state, type(c.state)
    return b"".join(ctypes.string_at(ctypes.addressof(st) + getattr(T, f).offset, getattr(T, f).size)
                    for f in ("z", "m", "u_prev", "params", "p"))


def test_a_dt_above_dt_max_is_refused_and_the_state_held_bitwise(ex1):
    sc, ctrl, out = ex1
    res, lib = out["double"]
    c = codegen.CompiledController(lib, res.name, res.manifest)
    dt_max = 4 * TS  # the default: 4 Ts
    assert c.params()["dt_max"][0] == dt_max and res.manifest["dt_max_ts"] == 4.0
    x, r = np.asarray(sc.x0) + 0.1, np.array([0.2, 0.1, -0.3])
    c.step(x, r)  # a state that is not the initial one
    for dt in (dt_max * (1 + 1e-12), 10 * TS, 10.0, 1e30):
        before, n_rej = _held(c), c.state.n_rejected
        rc, u = c.step(x, r, dt)
        assert rc == 5 and u == c.u_prev, dt  # <NAME>_ERR_DT, the held command
        assert _held(c) == before, dt  # z, m, u_prev and the parameters: bit for bit
        assert c.state.status == 2 | 4 and c.state.n_rejected == n_rej + 1, dt  # REJECTED | DT_MAX
    for dt in (math.inf, math.nan):  # not finite: the input error, held the same way
        before = _held(c)
        assert c.step(x, r, dt)[0] == 2 and _held(c) == before and c.state.status == 2
    z0, m0, u0 = c.z, c.m, c.u_prev
    rc, u = c.step(x, r, dt_max)  # dt_max itself is integrated over (and is off the rate: STATUS_RATE)
    zn, u_ref, _ = ctrl.step_function(dt_max, sc.limits)(z0, x, r, m0, u0)
    assert rc == 0 and u == float(u_ref) and c.state.status == 1
    np.testing.assert_array_equal(c.z, np.asarray(zn).ravel())


def test_set_params_checks_dt_max_and_dt_tol(ex1):
    sc, ctrl, out = ex1
    res, lib = out["double"]
    c = codegen.CompiledController(lib, res.name, res.manifest)
    names = [f["name"] for f in res.manifest["runtime_parameters"]]
    before = c.params()
    for nm, bad in (("dt_max", 0.5 * TS), ("dt_max", math.inf), ("dt_max", math.nan), ("dt_max", -1.0),
                    ("dt_tol", math.nan), ("dt_tol", -0.1), ("dt_tol", math.inf)):
        assert c.set_params({nm: bad}) == 100 + names.index(nm), (nm, bad)
        assert all(np.array_equal(c.params()[k], v) for k, v in before.items())
    assert c.set_params({"Ts": 2 * TS, "dt_max": 1.5 * TS}) == 100 + names.index("dt_max")  # < the new Ts
    assert c.set_params({"dt_max": 20 * TS}) == 0
    x, r = np.asarray(sc.x0), np.zeros(3)
    assert c.step(x, r, 10 * TS)[0] == 0 and c.state.status == 1  # within the new bound, off the rate


_CLIENT = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "{name}.h"

static int same({name}_real a, {name}_real b) {{ return memcmp(&a, &b, sizeof a) == 0; }}

int main(void) {{
  {name}_t c;
  {name}_params_t p, q;
  {name}_real x[{N}_N], r[{N}_N + 1], u = 0;
  int i, rc;
  for (i = 0; i < {N}_N; ++i) x[i] = 0.1f * ({name}_real)i;
  for (i = 0; i <= {N}_N; ++i) r[i] = 0.05f;
  {name}_init(&c);
  if ({name}_get_params(&c, &p) != {N}_OK || {name}_get_params(&c, 0) != {N}_ERR_NULL) return 1;
  /* dt_tol = NaN is refused (it would disable the rate check) */
  q = p;
  q.dt_tol = ({name}_real)NAN;
  if ({name}_set_params(&c, &q) != {N}_ERR_PARAM + {N}_P_dt_tol) return 2;
  /* the parameters go through set_params, and get_params returns what the step uses */
  q = p;
  q.u_max = 0.25f;
  if ({name}_set_params(&c, &q) != {N}_OK || {name}_get_params(&c, &p) != {N}_OK || !same(p.u_max, 0.25f)) return 3;
  for (i = 0; i < 20; ++i) {{
    if ({name}_step(&c, x, r, 0, &u) != {N}_OK || !(fabsf(u) <= 0.25f)) return 4;
  }}
  /* status: set by every call; a rejected sample clears the bits of the last good one */
  if ({name}_step(&c, x, r, 2 * p.Ts, &u) != {N}_OK || c.status != {N}_STATUS_RATE) return 5;
  x[0] = ({name}_real)NAN;
  if ({name}_step(&c, x, r, 0, &u) != {N}_ERR_INPUT || c.status != {N}_STATUS_REJECTED) return 6;
  x[0] = 0;
  if ({name}_step(&c, x, r, 10 * p.dt_max, &u) != {N}_ERR_DT
      || c.status != ({N}_STATUS_REJECTED | {N}_STATUS_DT_MAX)) return 7;
  rc = {name}_step(&c, x, r, 0, &u);
  if (rc != {N}_OK || c.status != 0u) return 8;
  /* every macro of the header, in the client's own type */
  {{
    {name}_real ts = {N}_TS;
    unsigned int bits = {N}_STATUS_RATE | {N}_STATUS_REJECTED | {N}_STATUS_DT_MAX;
    int codes = {N}_OK + {N}_ERR_NULL + {N}_ERR_INPUT + {N}_ERR_OUTPUT + {N}_ERR_EVAL + {N}_ERR_DT + {N}_ERR_PARAM;
    int sizes = {N}_N + {N}_NZ + {N}_NP + {N}_SZ_ARG + {N}_SZ_RES + {N}_SZ_IW + {N}_SZ_W;
    {name}_real half = ts * 0.5f;
    if ({name}_law(&c, x, r, 1, &u) != {N}_OK) return 9;
    printf("%d %u %d %lu %lu %d\n", codes, bits, sizes, {name}_sizeof(), {name}_work_bytes(), {P_SUM});
    if (!(half < ts) || {name}_sizeof() != (unsigned long)sizeof c) return 10;
  }}
  return 0;
}}
"""

STRICT = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-Wconversion", "-Wdouble-promotion", "-Wfloat-equal",
          "-Werror")


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_a_float_client_with_every_macro_and_function_builds_under_wconversion_and_runs(ex1, cc, tmp_path):
    found = codegen.find_compilers()
    if cc not in found:
        pytest.skip(f"{cc} not installed")
    sc, ctrl, out = ex1
    res, _ = out["float"]
    N = res.name.upper()
    header = (res.out_dir / f"{res.name}.h").read_text()
    macros = re.findall(rf"^#define ({N}_\w+)", header, re.M)
    p_fields = [m for m in macros if m.startswith(f"{N}_P_")]
    src = _CLIENT.format(name=res.name, N=N, P_SUM=" + ".join(p_fields))
    used = set(re.findall(rf"\b{N}_\w+", src))
    assert set(macros) - {f"{N}_H"} <= used, set(macros) - used  # every macro of the header is used
    funcs = set(re.findall(rf"\b({res.name}_[a-z_]+)\(", header))
    assert funcs <= set(re.findall(rf"\b({res.name}_[a-z_]+)\(", src)), funcs
    (tmp_path / "client.c").write_text(src)
    prog = tmp_path / "client"
    obj = tmp_path / "client.o"  # the client under the strict flags; the controller under the export's own
    for args in ([*found[cc], *STRICT, "-O2", f"-I{res.out_dir}", "-c", "-o", str(obj), str(tmp_path / "client.c")],
                 [*found[cc], *codegen.CFLAGS, "-o", str(prog), str(obj), *map(str, res.sources), "-lm"]):
        build = subprocess.run(args, capture_output=True, text=True)
        assert build.returncode == 0, build.stdout + build.stderr
    run = subprocess.run([str(prog)], capture_output=True, text=True)
    assert run.returncode == 0, (run.returncode, run.stdout)


def test_the_float_header_has_no_double_constant(ex1):
    _, _, out = ex1
    res, _ = out["float"]
    header = (res.out_dir / f"{res.name}.h").read_text()
    ts = re.search(rf"#define {res.name.upper()}_TS (\S+)", header).group(1)
    assert ts.endswith("F") and np.float32(float(ts[:-1])) == np.float32(TS)  # a float literal of Ts
    dres, _ = out["double"]
    assert re.search(rf"#define {dres.name.upper()}_TS 0\.001\b", (dres.out_dir / f"{dres.name}.h").read_text())


def test_the_header_says_which_fields_are_private(ex1):
    _, _, out = ex1
    res, _ = out["double"]
    header = (res.out_dir / f"{res.name}.h").read_text()
    struct = header[header.index("typedef struct {\n  " + f"{res.name}_real z["):]
    public, private = struct.split("/* private from here on */")
    assert "dt_tol" not in public and "params;" in private and " p[" in private  # dt_tol is a parameter now
    assert "get_params" in header


_UNITY = r"""
#include <stdio.h>
#include "{d}/ctl_d.c"
#include "{d}/ctl_d_casadi.c"
#include "{f}/ctl_f.c"
#include "{f}/ctl_f_casadi.c"
int main(void) {{
  ctl_d_t a;
  ctl_f_t b;
  double xa[CTL_D_N] = {{ {x} }}, ra[CTL_D_N + 1] = {{ {r} }}, ua = 0;
  float xb[CTL_F_N] = {{ {xf} }}, rb[CTL_F_N + 1] = {{ {rf} }}, ub = 0;
  ctl_d_init(&a);
  ctl_f_init(&b);
  if (ctl_d_step(&a, xa, ra, 0, &ua) != CTL_D_OK || ctl_f_step(&b, xb, rb, 0, &ub) != CTL_F_OK) return 1;
  if (sizeof(ctl_d_casadi_real) != sizeof(double) || sizeof(ctl_f_casadi_real) != sizeof(float)) return 2;
  printf("%.17g %.9g\n", ua, (double)ub);
  return 0;
}}
"""


def test_a_float_and_a_double_export_share_one_translation_unit(compiler, tmp_path):
    # #26 item 7: CasADi's casadi_real / casadi_int macros and internal names carry the file's prefix
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    dres = codegen.export(ctrl, tmp_path / "d", TS, "ctl_d", scenario=sc)
    fres = codegen.export(ctrl, tmp_path / "f", TS, "ctl_f", scenario=sc, precision="float")
    x, r = [0.3, -0.1], [0.2, 0.1, -0.3]
    src = _UNITY.format(d=dres.out_dir, f=fres.out_dir, x=", ".join(map(repr, x)), r=", ".join(map(repr, r)),
                        xf=", ".join(f"{v!r}f" for v in x), rf=", ".join(f"{v!r}f" for v in r))
    (tmp_path / "unity.c").write_text(src)
    prog = tmp_path / "unity"
    build = subprocess.run([compiler, *codegen.CFLAGS, f"-I{dres.out_dir}", f"-I{fres.out_dir}", "-o", str(prog),
                            str(tmp_path / "unity.c"), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stdout + build.stderr
    run = subprocess.run([str(prog)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout
    ua, ub = (float(v) for v in run.stdout.split())
    for res, u, prec in ((dres, ua, "double"), (fres, ub, "float")):  # each as its own library gives the same u
        lib = codegen.compile_library(res, tmp_path / f"{res.name}.so", cc=compiler)
        c = codegen.CompiledController(lib, res.name, res.manifest)
        rc, want = c.step(x, r)
        assert rc == 0 and (u == want if prec == "double" else abs(u - want) <= 1e-6 * max(1.0, abs(want))), prec


def test_every_external_function_has_a_prototype_and_the_deviations_are_recorded(ex1, compiler, tmp_path):
    _, _, out = ex1
    for prec, (res, _) in out.items():
        for src in sorted(res.out_dir.glob("*.c")):
            r = subprocess.run([compiler, *codegen.CFLAGS, "-Wmissing-prototypes", "-c", "-o",
                                str(tmp_path / "x.o"), str(src)], capture_output=True, text=True)
            assert r.returncode == 0, (prec, src.name, r.stdout + r.stderr)
        casadi_c = (res.out_dir / f"{res.name}_casadi.c").read_text()
        assert "casadi_real casadi_" not in casadi_c and "#define casadi_real" not in casadi_c
        n_eq = len(re.findall(r"w\[\d+\](?:==|!=)(?:0\b|w\[\d+\])", casadi_c))
        readme = (res.out_dir / "README.md").read_text()
        assert n_eq > 0 and f"{n_eq} comparisons" in readme and "## Deviation record" in readme
    abc = codegen.export(hysfuzz.examples.example1().controller("abc"), tmp_path / "abc", TS)
    assert "Hurwitz" not in (abc.out_dir / f"{abc.name}.h").read_text()  # the ABC has no k


def test_the_recorded_real_comparisons_test_truth_values_or_the_limits_only(ex1):
    # the deviation record's claim: every w[i]!=0 / w[i]==0 tests a comparison's or a logic operation's result
    # (0 or 1 exactly), every w[i]==w[j] a limit parameter (u_max, du_max: the branch without limits)
    _, ctrl, out = ex1
    res, _ = out["double"]
    packed = [f for f in res.manifest["runtime_parameters"] if f.get("packed", True)]
    n_lim = sum(f["size"] for f in packed[: [f["name"] for f in packed].index("u_max")])  # u_max's element of p
    limit_inputs = {f"arg[5][{n_lim}]", f"arg[5][{n_lim + 1}]"}
    last: dict[str, str] = {}
    seen = 0
    for line in (res.out_dir / f"{res.name}_casadi.c").read_text().splitlines():
        for m in re.finditer(r"w\[(\d+)\](==|!=)(0\b|w\[(\d+)\])", line):
            seen += 1
            src = last.get(m.group(1), "")
            if m.group(3) == "0":
                assert re.search(r"<=|>=|<|>|==|!=|&&|\|\|", src) and "?" not in src, (line, src)
            else:
                assert any(k in src or k in last.get(m.group(4), "") for k in limit_inputs), (line, src)
        a = re.match(r"\s*w\[(\d+)\]=(.*);", line)
        if a:
            last[a.group(1)] = a.group(2)
    assert seen == res.manifest["deviations"]["real_equality"] > 0
