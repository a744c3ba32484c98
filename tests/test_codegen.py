"""C export (#5): the generated code compiles with -Wall -Wextra -Werror and matches the CasADi Functions.

Every test is parametrised over every controller of every example's ``scenario.controllers``. The C code is
compiled once per module (fixtures) into tmp directories with the system's C compiler; without one the tests
skip.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

import hysfuzz
from hysfuzz import codegen
from hysfuzz.cli import main
from hysfuzz.codegen import exporter, render
from hysfuzz.codegen.verifier import _compare
from hysfuzz.errors import OutputExistsError, ParameterError

PAIRS = [(ex, c) for ex, fn in hysfuzz.examples.EXAMPLES.items() for c in fn().controllers]
TS = 1e-3


@pytest.fixture(scope="module")
def built(compiler, tmp_path_factory):
    """(scenario, controller, export result, compiled double-precision wrapper) per (example, controller)."""
    out = {}
    for ex, cname in PAIRS:
        sc = hysfuzz.examples.get(ex)
        ctrl = sc.controller(cname)
        d = tmp_path_factory.mktemp(f"{ex}_{cname}")
        res = codegen.export(ctrl, d / "gen", TS, scenario=sc)
        lib = codegen.compile_library(res, d / "lib.so", cc=compiler)
        out[(ex, cname)] = (sc, ctrl, res, codegen.CompiledController(lib, res.name, res.manifest))
    return out


def _py_step(ctrl, sc):
    """The sampled mode's step under the scenario's limits, ``(z, x, r, m, u_prev) -> (z_next, u, m_next)``."""
    if sc.limits is None:
        f = ctrl.step_function(TS)
        return lambda z, x, r, m, u_prev: f(z, x, r, m)
    return ctrl.step_function(TS, sc.limits)


def _compare_points(ctrl, compiled, sc, n_points=300, seed=1):
    """Largest relative difference C vs CasADi of law u, step u, z_next and m_next at random points (the step
    under the scenario's limits, from random held values u_prev)."""
    p = codegen.random_points(ctrl, n_points, seed)
    law = np.asarray(ctrl.law_function.map(n_points)(p["x"].T, p["z"].T, p["r"].T, p["s"].reshape(1, -1))).ravel()
    f = ctrl.step_function(TS) if sc.limits is None else ctrl.step_function(TS, sc.limits)
    ins = [p["z"].T, p["x"].T, p["r"].T, p["m"].T] + ([] if sc.limits is None else [p["u_prev"].reshape(1, -1)])
    zn, u, mn = f.map(n_points)(*ins)
    zn, u, mn = np.asarray(zn).T, np.asarray(u).ravel(), np.asarray(mn).T
    worst = 0.0
    n_ok = 0
    for i in range(n_points):
        if not (np.isfinite(law[i]) and np.isfinite(u[i]) and np.all(np.isfinite(zn[i]))):
            continue
        n_ok += 1
        compiled.z = p["z"][i]
        rc, lc = compiled.law(p["x"][i], p["r"][i], p["s"][i])
        assert rc == 0
        compiled.m = p["m"][i]
        compiled.u_prev = p["u_prev"][i]
        rc, uc = compiled.step(p["x"][i], p["r"][i])
        assert rc == 0
        for a, b in ((lc, law[i]), (uc, u[i]), (compiled.z, zn[i]), (compiled.m, mn[i])):
            worst = max(worst, float(np.max(np.abs(np.asarray(a) - b) / np.maximum(1.0, np.abs(b)))))
    assert n_ok > 0.9 * n_points
    # the points exercise every branch of the direction detector: start (s_prev = 0), keep and flip
    s_prev, s_new = p["m"][:, 1], mn[:, 1]
    for sp in (-1.0, 0.0, 1.0):
        assert np.any((s_prev == sp) & (s_new == (sp or 1.0))) and np.any((s_prev == sp) & (s_new == -(sp or 1.0)))
    return worst


@pytest.mark.parametrize("pair", PAIRS, ids=[f"{e}-{c}" for e, c in PAIRS])
def test_compiled_matches_casadi_at_random_points(built, pair):
    sc, ctrl, res, compiled = built[pair]
    # same expression graph, IEEE double both ways: agreement at the level of the last bit
    assert _compare_points(ctrl, compiled, sc) <= 4 * np.finfo(float).eps


@pytest.mark.parametrize("pair", PAIRS, ids=[f"{e}-{c}" for e, c in PAIRS])
def test_closed_loop_with_compiled_step_matches_sampled_mode(built, pair):
    sc, ctrl, res, compiled = built[pair]
    T = sc.T if pair[0] == "example1" else 2.0  # the whole run for example 1, the start of the others
    d, det = codegen.closed_loop_difference(sc, ctrl, compiled, TS, T, res.manifest)
    if pair == ("example3", "abc") and sc.limits is None:
        # known: without a bound the ABC at the paper's gains diverges on example 3 at Ts = 1e-3 in the sampled
        # mode (within 5 ms); the compiled loop is compared over the samples the simulator produced before its
        # failure (with the examples' u_max = 10 it runs to the end)
        assert det["closed_loop_status"] == "failed" and "diverged" in det["closed_loop_message"]
        assert 1 < det["closed_loop_samples"] < 100
    else:
        assert det["closed_loop_status"] == "ok"
        assert det["closed_loop_samples"] == int(round(T / TS)) + 1
    assert det["closed_loop_rejected"] == 0
    # the C clamps to the scenario's bound (the examples: the paper's u_s = 10), as the sampled mode does
    assert det["closed_loop_max_u_c"] <= sc.u_max and det["closed_loop_max_u_python"] <= sc.u_max
    # the Python step at the C's inputs, at every sample: the whole step map along the C's trajectory
    assert max(det["closed_loop_lockstep"].values()) <= 1e-12
    if det["closed_loop_clamped"] and pair == ("example2", "abc"):
        # a switching loop (u jumps between -10 and 10): rounding moves a switch by a sample, the trajectories
        # part (codegen.verifier._judged); the lockstep above and the MSE are what is compared
        assert det["closed_loop_mse_rel"] <= 1e-3
        return
    assert det["closed_loop_s_mismatch"] == 0
    # x, u, w and z at every sample; y, u and z also separately
    assert d <= 1e-9 and det["closed_loop_max_rel"] <= 1e-9
    assert max(det["closed_loop_max_abs_y"], det["closed_loop_max_abs_u"], det["closed_loop_max_abs_z"]) <= d


@pytest.mark.parametrize("pair", PAIRS, ids=[f"{e}-{c}" for e, c in PAIRS])
def test_invalid_measurement_holds_u_and_parameters(built, pair):
    sc, ctrl, res, compiled = built[pair]
    compiled.init()
    np.testing.assert_array_equal(compiled.z, ctrl.initial_state())  # init sets the scenario's z(0)
    np.testing.assert_array_equal(compiled.m, [sc.u0, 0.0])  # at rest at u0, no direction yet
    np.testing.assert_array_equal(compiled.m, ctrl.initial_memory(sc.u0))
    assert compiled.u_prev == sc.u0
    r = np.asarray(sc.reference.function(ctrl.n)(0.0)).ravel()
    rc, u1 = compiled.step(sc.x0, r)
    assert rc == 0
    z1, m1 = compiled.z, compiled.m
    for x, rr in (([np.nan, 0.0], r), (sc.x0, np.r_[r[:-1], np.inf]), ([0.0, -np.inf], r)):
        rc, u = compiled.step(x, rr)
        assert rc == 2  # <NAME>_ERR_INPUT
        assert u == u1 and compiled.u_prev == u1
        np.testing.assert_array_equal(compiled.z, z1)
        np.testing.assert_array_equal(compiled.m, m1)
    assert compiled.state.n_rejected == 3 and compiled.state.n_steps == 1
    rc, u2 = compiled.step(sc.x0, r)  # a valid sample after the invalid ones continues from the held state
    zn, u_ref, mn = _py_step(ctrl, sc)(z1, sc.x0, r, m1, u1)
    assert rc == 0 and u2 == float(u_ref)
    np.testing.assert_array_equal(compiled.z, np.asarray(zn).ravel())
    np.testing.assert_array_equal(compiled.m, np.asarray(mn).ravel())


@pytest.mark.skipif("iafc" not in hysfuzz.examples.example1().controllers, reason="no IAFC")
def test_non_finite_result_is_rejected(built):
    # theta_g = 0 makes g-hat = 0 and the law (20) divide by zero: the wrapper must hold u and z
    sc, ctrl, res, compiled = built[("example1", "iafc")]
    compiled.init()
    z = ctrl.initial_state().copy()
    z[ctrl.blocks["theta_f"]:] = 0.0
    compiled.z = z
    compiled.u_prev = 0.25
    m = compiled.m
    r = np.asarray(sc.reference.function(2)(0.0)).ravel()
    assert not np.isfinite(float(ctrl.step_function(TS)(z, sc.x0, r, m)[1]))
    rc, u = compiled.step(sc.x0, r)
    assert rc == 3 and u == 0.25
    np.testing.assert_array_equal(compiled.z, z)
    np.testing.assert_array_equal(compiled.m, m)


def test_single_precision_build(built, compiler, tmp_path):
    sc, ctrl, _, _ = built[PAIRS[0]]
    res = codegen.export(ctrl, tmp_path / "gen", TS, scenario=sc, precision="float")
    lib = codegen.compile_library(res, tmp_path / "libf.so", cc=compiler)
    cf = codegen.CompiledController(lib, res.name, res.manifest)
    rep = _compare(ctrl, res, cf, None, 200, 0, None, "float", 1e-3, compiler)
    eps32 = float(np.finfo(np.float32).eps)
    # really single precision (not bit-equal to double), and within a few thousand float ulps relative
    assert eps32 / 100 < rep.max_rel < 1e-3
    assert rep.invalid_input_ok


def test_generated_files_say_what_made_them(built):
    sc, ctrl, res, _ = built[PAIRS[0]]
    for fn in (f"{res.name}.c", f"{res.name}.h", f"{res.name}_casadi.c", "main.c"):
        text = (res.out_dir / fn).read_text()
        assert f"Scenario: {sc.name}" in text
        assert f"hysfuzz {hysfuzz.__version__}" in text or "hysfuzz 0.1.0" in text
        assert "Sample time Ts = 0.001 s" in text and "explicit Euler" in text
    m = json.loads((res.out_dir / "manifest.json").read_text())
    assert m["scenario"] == sc.name and m["controller"] == ctrl.name and m["sample_time"] == TS
    assert m["initial_state"] == ctrl.initial_state().tolist()
    hdr = (res.out_dir / f"{res.name}_casadi.h").read_text()
    assert f"#define {res.name}_cs_step_SZ_W {m['sizes']['step']['sz_w']}" in hdr
    assert m["initial_memory"] == [sc.u0, 0.0] and m["direction_band"] == ctrl.direction_band
    assert "direction" in m["sign_rule"] and "u_prev" not in m["sign_rule"]
    h = (res.out_dir / f"{res.name}.h").read_text()
    assert f"{res.name}_real m[2];" in h and "[p, s_prev]" in h
    assert res.name == f"{sc.name}_{ctrl.name}"  # the default name says example and controller (#14 item 8)
    assert set(res.files) == {p.name for p in res.out_dir.iterdir()}


def test_example_program_recorded_and_closed_loop(built, compiler, tmp_path):
    sc, ctrl, res, _ = built[PAIRS[0]]
    prog = codegen.compile_program(res, tmp_path / "demo", cc=compiler)
    sim = hysfuzz.simulate(sc, ctrl, mode="sampled", T=0.5, dt=TS)
    rows = "\n".join(",".join(f"{v:.17g}" for v in np.r_[sim.x[k], sim.r[k]]) for k in range(sim.t.size))
    out = subprocess.run([str(prog), "--recorded", "-"], input="x1,x2,r0,r1,r2\n" + rows, capture_output=True,
                         text=True, check=True).stdout.split()
    np.testing.assert_allclose(np.array(out, dtype=float), sim.u, rtol=1e-15, atol=0)
    demo = subprocess.run([str(prog), "0.5"], capture_output=True, text=True, check=True).stdout.splitlines()
    data = np.array([line.split(",") for line in demo[1:]], dtype=float)  # t, y, y_m, u every 10 ms
    idx = np.rint(data[:, 0] / TS).astype(int)
    np.testing.assert_allclose(data[:, 1], sim.y[idx], atol=1e-8)  # printed with 9 digits
    np.testing.assert_allclose(data[:, 3], sim.u[idx], rtol=1e-8, atol=1e-8)
    bench = subprocess.run([str(prog), "--bench", "2000"], capture_output=True, text=True, check=True).stdout
    # timed on the inputs of its own closed loop over the scenario's T (#26 item 8): whole trajectories replayed,
    # whose u sum to the sampled loop's (the checksum, printed with 6 digits)
    n = int(round(sc.T / TS)) + 1
    assert f"{n} calls of {res.name}_step on the recorded closed loop" in bench and "rejected 0" in bench
    full = hysfuzz.simulate(sc, ctrl, mode="sampled", dt=TS)
    checksum = float(bench.split("checksum ")[1].split(",")[0])
    assert checksum == pytest.approx(float(np.sum(full.u)), rel=1e-5)


# -- bad input and file handling ----------------------------------------------------------------------------------
def test_export_rejects_bad_input(tmp_path):
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    for kwargs, what in [
        ({"sample_time": 0.0}, "sample_time"), ({"sample_time": -1e-3}, "sample_time"),
        ({"sample_time": float("nan")}, "sample_time"), ({"name": "1abc"}, "name"), ({"name": "int"}, "name"),
        ({"name": "a-b"}, "name"), ({"substeps": 0}, "substeps"),
    ]:
        with pytest.raises(ParameterError, match=what):
            codegen.export(ctrl, tmp_path / "g", **kwargs)
    with pytest.raises(ParameterError, match="controller"):
        codegen.export("iafc", tmp_path / "g")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ParameterError, match="directory"):
        codegen.export(ctrl, tmp_path / "file")
    assert not (tmp_path / "g").exists()


def test_export_refuses_non_empty_directory_unless_forced(tmp_path):
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    out = tmp_path / "gen"
    out.mkdir()
    codegen.export(ctrl, out, TS, scenario=sc)  # an empty directory is fine
    (out / "notes.txt").write_text("mine")
    (out / "main.c").write_text("old")
    with pytest.raises(OutputExistsError, match="force"):
        codegen.export(ctrl, out, TS, scenario=sc)
    assert (out / "main.c").read_text() == "old"
    res = codegen.export(ctrl, out, 2e-3, scenario=sc, force=True)
    assert (out / "notes.txt").read_text() == "mine"  # other files are left alone
    assert "0.002" in (out / "main.c").read_text() and res.manifest["sample_time"] == 2e-3
    assert [p.name for p in tmp_path.iterdir()] == ["gen"]  # no temporary directory left behind


def test_export_failure_leaves_nothing(tmp_path, monkeypatch):
    sc = hysfuzz.examples.example1()

    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr(exporter, "render", boom)
    with pytest.raises(RuntimeError):
        codegen.export(sc.controller("iafc"), tmp_path / "gen", TS, scenario=sc)
    assert list(tmp_path.iterdir()) == []


# -- CLI ------------------------------------------------------------------------------------------------------------
def test_cli_codegen_verify(compiler, tmp_path):
    out = tmp_path / "gen"
    r = CliRunner().invoke(main, ["codegen", "example1", "--controller", "iafc", "--out", str(out), "--verify",
                                  "--points", "100", "--T", "5", "--json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    v = data["verify"]
    assert v["ok"] and v["max_abs"] <= 1e-12 and v["closed_loop_max_abs"] <= 1e-9 and v["closed_loop_T"] == 5.0
    assert v["step_m_max_abs"] <= 1e-12 and v["closed_loop_status"] == "ok"
    assert (out / "Makefile").exists() and (out / "example1_iafc.h").exists()


def test_cli_codegen_verify_reports_a_diverging_closed_loop(compiler, tmp_path):
    # without its bound the ABC on example 3 diverges at Ts = 1e-3 (the simulator's failure); verify compares up
    # to it and says so
    r = CliRunner().invoke(main, ["codegen", "example3", "--controller", "abc", "--out", str(tmp_path / "g"),
                                  "--verify", "--points", "50", "--u-max", "inf"])
    # C equals Python, but the closed loop did not run to the end: not OK (#13 item 5)
    assert r.exit_code == 1, r.output
    assert "closed loop: the sampled simulation failed at t = " in r.output and "diverged" in r.output
    lines = r.output.strip().splitlines()
    assert any(line.startswith("C equals Python: OK") for line in lines)
    assert any(line.startswith("closed loop ran to the end: NO (failed at t = ") for line in lines)
    assert lines[-1] == "FAILED: the closed loop did not run to the end"


def test_cli_codegen_verify_ok_says_both_on_their_own_lines(compiler, tmp_path):
    r = CliRunner().invoke(main, ["codegen", "example1", "--controller", "abc", "--out", str(tmp_path / "g"),
                                  "--verify", "--points", "50", "--T", "0.5"])
    assert r.exit_code == 0, r.output
    lines = r.output.strip().splitlines()
    assert any(line.startswith("C equals Python: OK") for line in lines)
    assert "closed loop ran to the end: yes (0.5 s)" in lines and lines[-1] == "OK"


@pytest.mark.parametrize("name", ["casadi", "casadi_f0", "exp", "sin", "tanh", "main", "memcpy", "_Bool",
                                  "restrict", "__x", "_Foo"])
def test_export_refuses_reserved_names(tmp_path, name):
    sc = hysfuzz.examples.example1()
    with pytest.raises(ParameterError, match="name must not be"):
        codegen.export(sc.controller("iafc"), tmp_path / "g", TS, name, scenario=sc)
    assert not (tmp_path / "g").exists()


def test_output_folder_follows_the_umask_and_keeps_an_existing_mode(tmp_path):
    import os
    import stat

    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    old = os.umask(0o027)
    try:
        codegen.export(ctrl, tmp_path / "new", TS)
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new").stat().st_mode) == 0o750  # 0777 & ~027, not mkdtemp's 0700
    (tmp_path / "mine").mkdir()
    os.chmod(tmp_path / "mine", 0o711)
    codegen.export(ctrl, tmp_path / "mine", TS)
    assert stat.S_IMODE((tmp_path / "mine").stat().st_mode) == 0o711


def test_cli_verify_checks_come_before_anything_is_written(tmp_path):
    out = tmp_path / "g"
    r = CliRunner().invoke(main, ["codegen", "example1", "--out", str(out), "--dt", "0.5", "--T",
                                  "0.1", "--verify"])
    assert r.exit_code == 2 and "--T must be at least one --dt for --verify (got --T 0.1, --dt 0.5)" in r.output, \
        r.output
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, message", [
    (["example9", "--out", "{d}/g"], "example must be one of"),
    (["example1", "--controller", "nope", "--out", "{d}/g"], "controller must be one of"),
    (["example1", "--dt", "0", "--out", "{d}/g"], "--dt must be positive"),
    (["example1", "--dt", "-1e-3", "--out", "{d}/g"], "--dt must be positive"),
    (["example1", "--out", "{d}/full"], "has files in it"),
])
def test_cli_codegen_errors(tmp_path, args, message):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x.txt").write_text("x")
    r = CliRunner().invoke(main, ["codegen", *[a.format(d=tmp_path) for a in args]])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hysfuzz codegen: error:") and message in lines[0]
    assert not (tmp_path / "g").exists()


# -- templates (#14) --------------------------------------------------------------------------------------------------
def test_templates_are_package_data_and_render_the_fixed_lines():
    """The templates ship in the package and render the API lines; a missing placeholder is an error."""
    from importlib import resources

    shipped = {p.name for p in resources.files("hysfuzz.codegen").joinpath("templates").iterdir()}
    assert {"wrapper.c", "wrapper.h", "main.c", "Makefile", "README.md"} <= shipped
    m = {"n": 2, "n_states": 3, "direction_band": 0.1, "direction_width": 0.1, "sample_time": 0.001, "dt_max_ts": 4.0,
         "limits": {"u_max": 10.0, "du_max": "inf", "adaptation_when_saturated": "applied"}}
    from hysfuzz.codegen.parameters import Field

    kw = dict(real="double", np=1, wr={"sz_arg": 5, "sz_res": 3, "sz_iw": 1, "sz_w": 9},
              fields=[Field("Ts", 1, "positive", "sample time")])
    h = render.render("wrapper.h", banner="/* b */\n", name="ctl", N="CTL", n=2, nz=3, m=m, plant=False,
                      cflags=" ".join(codegen.CFLAGS), blocks=[("theta_f", 0, 1), ("theta_g", 2, 2)], **kw)
    lines = h.splitlines()
    assert lines[:3] == ["/* b */", "#ifndef CTL_H", "#define CTL_H"]
    assert " *   z[0..1]: theta_f" in lines and " *   z[2..2]: theta_g" in lines
    assert "#define CTL_TS 0.001  /* designed sample time (s), the default params.Ts */" in lines
    assert "int ctl_step(ctl_t* c, const ctl_real x[CTL_N], const ctl_real r[CTL_N + 1], ctl_real dt," in lines
    assert "  ctl_real Ts;  /* sample time */" in lines and "#define CTL_P_Ts 0  /* Ts: positive */" in lines
    assert h.endswith("#endif /* CTL_H */\n")
    mk = render.render("Makefile", name="ctl", plant=True, cflags="-O2", real="double")
    assert "\t$(CC) $(CFLAGS) -o $@ main.c $(SRC) ctl_plant.c -lm" in mk.splitlines()
    assert "ctl_plant.c" not in render.render("Makefile", name="ctl", plant=False, cflags="-O2", real="double")
    with pytest.raises(Exception, match="'N' is undefined"):
        render.render("wrapper.h", banner="", name="ctl", n=2, nz=3, m=m, plant=False, cflags="", blocks=[], **kw)
    assert render.c_array([1, 0.5, 2, 3, 4]) == "1.0, 0.5, 2.0, 3.0,\n    4.0"
    assert render.c_comment("a */ b /* c") == "a * / b / * c"
