"""The exported C as a firmware engineer uses it (#14 items 1-3, 8): instances, runtime parameters, elapsed time.

Every number compared comes from the controller's own CasADi Functions in Python (``step_function``), built
for the same parameters with ``Controller.replace``; in double the C code must agree to the last bits.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

import hysfuzz
from hysfuzz import codegen
from hysfuzz.codegen import parameters

TS = 1e-3
CASES = [("example1", "iafc"), ("example1", "abc"), ("example3", "iafc")]


@pytest.fixture(scope="module")
def libs(compiler, tmp_path_factory):
    out = {}
    for ex, cname in CASES:
        sc = hysfuzz.examples.get(ex)
        ctrl = sc.controller(cname)
        d = tmp_path_factory.mktemp(f"{ex}_{cname}")
        # without actuator limits (u_max = inf): these tests follow the parameters and the state through
        # the unclamped step; the limits have their own tests (tests/test_codegen_limits.py)
        res = codegen.export(ctrl, d / "gen", TS, scenario=sc, u_max=float("inf"))
        lib = codegen.compile_library(res, d / "lib.so", cc=compiler)
        out[(ex, cname)] = (sc, ctrl, res, lib)
    return out


def _inputs(ctrl, sc, count, seed=3):
    rng = np.random.default_rng(seed)
    x = np.asarray(sc.x0) + 0.3 * rng.standard_normal((count, ctrl.n))
    r = 0.5 * rng.standard_normal((count, ctrl.n + 1))
    return x, r


def _python_run(ctrl, Ts, z, m, xs, rs):
    """u and z along a sequence of (x, r) through the Python step function."""
    f = ctrl.step_function(Ts)
    us, zs = [], []
    for x, r in zip(xs, rs, strict=True):
        zn, u, mn = f(z, x, r, m)
        z, m = np.asarray(zn).ravel(), np.asarray(mn).ravel()
        us.append(float(u))
        zs.append(z)
    return np.array(us), np.array(zs)


@pytest.mark.parametrize("case", CASES, ids=[f"{e}-{c}" for e, c in CASES])
def test_set_params_then_step_equals_replace(libs, case):
    sc, ctrl, res, lib = libs[case]
    c = codegen.CompiledController(lib, res.name, res.manifest)
    np.testing.assert_array_equal(np.concatenate(list(c.params().values())),
                                  np.r_[parameters.pack(ctrl, parameters.values(ctrl, TS)), np.inf, np.inf,
                                        0.5, 4 * TS])  # the defaults: the controller's, then the limits u_max,
    # du_max (inf: this export has none), then the wrapper's dt_tol = 0.5 and dt_max = 4 Ts
    xs, rs = _inputs(ctrl, sc, 40)
    for ck, Tk in parameters.random_controllers(ctrl, TS, 3, seed=5)[1:]:
        c.init()
        assert c.set_params(parameters.values(ck, Tk)) == 0
        z0, m0 = c.z, c.m
        u_py, z_py = _python_run(ck, Tk, z0, m0, xs, rs)
        u_c = np.array([c.step(x, r)[1] for x, r in zip(xs, rs, strict=True)])
        np.testing.assert_allclose(u_c, u_py, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(c.z, z_py[-1], rtol=1e-13, atol=1e-13)
        # and the default parameters give another trajectory (the parameters are really used)
        assert np.max(np.abs(u_c - _python_run(ctrl, TS, z0, m0, xs, rs)[0])) > 1e-6


@pytest.mark.parametrize("case", CASES, ids=[f"{e}-{c}" for e, c in CASES])
def test_set_params_refuses_each_broken_rule_and_keeps_the_old_parameters(libs, case):
    sc, ctrl, res, lib = libs[case]
    c = codegen.CompiledController(lib, res.name, res.manifest)
    before = c.params()
    fields = parameters.fields(ctrl)
    for i, f in enumerate(fields):
        good = before[f.name]
        bad = {"positive": [0.0, -1.0], "nonnegative": [-1e-9], "finite": [np.nan, np.inf],
               "hurwitz": [-1.0], "last_positive": [0.0],
               "width": [-1e-9, float(before.get("band", [0.0])[0]) + 1e-6]}[f.rule] + [np.nan]  # width <= band
        for b in bad:
            v = good.copy()
            v[-1 if f.rule == "last_positive" else 0] = b
            assert c.set_params({f.name: v}) == 100 + i, (f.name, b)  # <NAME>_ERR_PARAM + the field's index
            for k, old in before.items():
                np.testing.assert_array_equal(c.params()[k], old)
    if any(f.rule == "hurwitz" for f in fields):  # s^2 + 10 s - 1: a root in the right half plane
        assert c.set_params({"k": before["k"] * np.array([1.0, -1.0])}) == 100 + [f.name for f in fields].index("k")
    assert c.set_params(before) == 0


def test_elapsed_time_integrates_over_dt_and_flags_a_wrong_call_rate(libs):
    sc, ctrl, res, lib = libs[("example1", "iafc")]
    c = codegen.CompiledController(lib, res.name, res.manifest)
    xs, rs = _inputs(ctrl, sc, 3)
    for dt, flagged in ((0.0, False), (TS, False), (1.2 * TS, False), (2 * TS, True), (3.5 * TS, True),
                        (0.3 * TS, True)):
        c.init()
        z0, m0 = c.z, c.m
        rc, u = c.step(xs[0], rs[0], dt)
        zn, u_ref, _ = ctrl.step_function(dt or TS)(z0, xs[0], rs[0], m0)
        assert rc == 0 and u == float(u_ref)
        np.testing.assert_array_equal(c.z, np.asarray(zn).ravel())
        assert bool(c.state.status & 1) == flagged and c.state.n_off_rate == int(flagged), dt
    assert c.set_params({"dt_tol": 1.5}) == 0  # the tolerance is the caller's: 2 Ts is now within it
    c.step(xs[1], rs[1], 2 * TS)
    assert c.state.status == 0
    z_before = c.z
    for bad in (-TS, np.nan, np.inf):
        rc, _ = c.step(xs[2], rs[2], bad)
        assert rc == 2
        np.testing.assert_array_equal(c.z, z_before)


_TWO = r"""
#include <stdio.h>
#include "{name}.h"
int main(void) {{
  {name}_t a, b;
  {name}_params_t p;
  {name}_real x[{N}_N], r[{N}_N + 1], ua, ub;
  double v;
  int i, rc;
  {name}_init(&a);
  {name}_init(&b);
  p = {name}_params_default;
  p.{field} = ({name}_real)({factor} * (double)p.{field});
  p.Ts = ({name}_real)(2.0 * (double)p.Ts);
  rc = {name}_set_params(&b, &p);
  if (rc != {N}_OK) return 10 + rc;
  for (;;) {{
    for (i = 0; i < 2 * {N}_N + 1; ++i) {{
      if (scanf("%lf", &v) != 1) return 0;
      if (i < {N}_N) x[i] = ({name}_real)v; else r[i - {N}_N] = ({name}_real)v;
    }}
    if ({name}_step(&a, x, r, 0, &ua) != {N}_OK || {name}_step(&b, x, r, 0, &ub) != {N}_OK) return 3;
    printf("%.17g %.17g\n", (double)ua, (double)ub);
  }}
}}
"""


@pytest.mark.parametrize("case, field", [(("example1", "iafc"), "gamma1"), (("example1", "abc"), "gamma")])
def test_two_instances_interleaved_in_one_program_follow_their_own_controllers(libs, compiler, tmp_path, case,
                                                                               field):
    sc, ctrl, res, _ = libs[case]
    name, N = res.name, res.name.upper()
    (tmp_path / "two.c").write_text(_TWO.format(name=name, N=N, field=field, factor=3.0))
    prog = tmp_path / "two"
    subprocess.run([compiler, *codegen.CFLAGS, f"-I{res.out_dir}", "-o", str(prog), str(tmp_path / "two.c"),
                    *map(str, res.sources), "-lm"], check=True, capture_output=True)
    xs, rs = _inputs(ctrl, sc, 60)
    rows = "\n".join(" ".join(f"{v:.17g}" for v in np.r_[x, r]) for x, r in zip(xs, rs, strict=True))
    out = subprocess.run([str(prog)], input=rows, capture_output=True, text=True, check=True).stdout
    ua, ub = np.array([line.split() for line in out.splitlines()], dtype=float).T
    z0, m0 = ctrl.initial_state(), ctrl.initial_memory(sc.u0)
    other = ctrl.replace(**{field: 3.0 * getattr(ctrl, field)})
    np.testing.assert_allclose(ua, _python_run(ctrl, TS, z0, m0, xs, rs)[0], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(ub, _python_run(other, 2 * TS, z0, m0, xs, rs)[0], rtol=1e-13, atol=1e-13)
    assert np.max(np.abs(ua - ub)) > 1e-6


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) not installed")
@pytest.mark.parametrize("precision", ["double", "float"])
def test_objects_have_no_writable_static_data_and_only_prefixed_globals(compiler, tmp_path, precision):
    sc = hysfuzz.examples.example1()
    res = codegen.export(sc.controller("iafc"), tmp_path / "gen", TS, scenario=sc, precision=precision)
    objs = []
    for src in res.sources:
        obj = tmp_path / (src.stem + ".o")
        subprocess.run([compiler, *codegen.CFLAGS, "-c", "-o", str(obj), str(src)], check=True, capture_output=True)
        objs.append(obj)
    table = subprocess.run(["nm", *map(str, objs)], capture_output=True, text=True, check=True).stdout
    syms = [line.split() for line in table.splitlines() if len(line.split()) == 3]
    assert syms, table
    writable = [s for s in syms if s[1] in "BbDdCGgSs"]
    assert writable == [], writable  # no .bss, .data or common symbols: every instance owns its memory
    defined_globals = [s[2] for s in syms if s[1].isupper() and s[1] not in "U"]
    assert defined_globals and all(g.startswith(res.name + "_") for g in defined_globals), defined_globals
    undefined = {s[1] for s in (line.split() for line in table.splitlines()) if len(s) == 2 and s[0] == "U"}
    libm_double = set(codegen.postprocess.LIBM)
    libm_float = {f + "f" for f in libm_double}
    if precision == "float":  # float libm only: nothing computed in double
        assert undefined & libm_float and not undefined & libm_double, undefined
    else:
        assert undefined & libm_double and not undefined & libm_float, undefined


_CLIENT = r"""
/* An independent client of the exported example-1 controller: its own plant (paper (31)), RK4 with four steps
 * per sample and the hysteresis (2) by its exact monotone-step update; only the exported header is used. */
#include <math.h>
#include <stdio.h>
#include "{name}.h"

static void rhs(const double x[2], double w, double dx[2]) {{
  dx[0] = x[1];
  dx[1] = (1.0 - exp(-x[1])) / (1.0 + exp(-x[1])) + (2.0 + sin(x[0] * x[1])) * w;
}}

int main(void) {{
  const double Ts = 1e-3, alpha = 1.0, B = 0.345, c = 3.1635, T = {T};
  const long N = (long)(T / Ts + 0.5);
  double x[2] = {{0.3, 0.0}}, w = 0.0, u_prev = 0.0, sum = 0.0;
  long k;
  int j, i;
  {name}_t ctl;
  {name}_init(&ctl);
  for (k = 0; k <= N; ++k) {{
    double t = (double)k * Ts, r[3], u, e, du, s, hh, h = Ts / 4, k1[2], k2[2], k3[2], k4[2], xt[2];
    r[0] = 0.5 * sin(2.3 * t);
    r[1] = 0.5 * 2.3 * cos(2.3 * t);
    r[2] = -0.5 * 2.3 * 2.3 * sin(2.3 * t);
    e = r[0] - x[0];
    sum += e * e;
    if ({name}_step(&ctl, x, r, 0.0, &u) != 0) return 3;
    du = u - u_prev;  /* (2) over the monotone step u_prev -> u */
    s = (du > 0) - (du < 0);
    hh = s * (B - c) / alpha;
    w = c * u + hh + (w - c * u_prev - hh) * exp(-alpha * fabs(du));
    u_prev = u;
    for (j = 0; j < 4; ++j) {{
      rhs(x, w, k1);
      for (i = 0; i < 2; ++i) xt[i] = x[i] + h / 2 * k1[i];
      rhs(xt, w, k2);
      for (i = 0; i < 2; ++i) xt[i] = x[i] + h / 2 * k2[i];
      rhs(xt, w, k3);
      for (i = 0; i < 2; ++i) xt[i] = x[i] + h * k3[i];
      rhs(xt, w, k4);
      for (i = 0; i < 2; ++i) x[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }}
  }}
  printf("%.17g\n", sum / (double)(N + 1));
  return 0;
}}
"""


def test_independent_client_with_its_own_plant_reproduces_the_sampled_mse(libs, compiler, tmp_path):
    sc, ctrl, res, _ = libs[("example1", "iafc")]
    T = 5.0
    (tmp_path / "client.c").write_text(_CLIENT.format(name=res.name, T=T))
    prog = tmp_path / "client"
    subprocess.run([compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{res.out_dir}", "-o", str(prog),
                    str(tmp_path / "client.c"), *map(str, res.sources), "-lm"], check=True, capture_output=True)
    mse_c = float(subprocess.run([str(prog)], capture_output=True, text=True, check=True).stdout)
    mse_py = hysfuzz.simulate(sc, ctrl, mode="sampled", T=T, dt=TS).mse()
    assert sc.u0 == 0.0 and mse_py > 1e-5
    assert abs(mse_c - mse_py) <= 1e-9 * mse_py, (mse_c, mse_py)
