"""Actuator limits in the exported C (#16 item 1): the step clamps as the sampled mode does, the limits are runtime
parameters, verify compares with the scenario's own bounded loop.

Every number compared comes from the Python sampled step under limits (``Controller.step_function(Ts, limits)``),
the expressions the C is generated from; the bound itself (u_max = 10) is the paper's u_s, the examples' default.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import hysfuzz
from hysfuzz import codegen
from hysfuzz.cli import main
from hysfuzz.codegen import exporter, parameters, render
from hysfuzz.controllers.limits import ActuatorLimits
from hysfuzz.errors import ParameterError

TS = 1e-3


@pytest.fixture(scope="module")
def ex2_abc(compiler, tmp_path_factory):
    """Example 2's ABC exported with the scenario's limits (u_max = 10) and without (u_max = inf), compiled."""
    sc = hysfuzz.examples.get("example2")
    ctrl = sc.controller("abc")
    out = {}
    for tag, um in (("bounded", None), ("unbounded", math.inf)):
        d = tmp_path_factory.mktemp(f"ex2abc_{tag}")
        res = codegen.export(ctrl, d / "gen", TS, scenario=sc, u_max=um)
        lib = codegen.compile_library(res, d / "lib.so", cc=compiler)
        out[tag] = (res, codegen.CompiledController(lib, res.name, res.manifest))
    return sc, ctrl, out


def test_export_defaults_are_the_scenarios_limits_and_u_max_overrides(ex2_abc):
    sc, ctrl, out = ex2_abc
    res, c = out["bounded"]
    assert sc.u_max == 10.0 and math.isinf(sc.du_max)  # the paper's u_s, no rate limit
    p = c.params()
    assert p["u_max"][0] == 10.0 and math.isinf(p["du_max"][0])
    assert res.manifest["limits"] == {"u_max": 10.0, "du_max": "inf", "adaptation_when_saturated": "applied"}
    json.loads((res.out_dir / "manifest.json").read_text(), parse_constant=lambda s: pytest.fail(s))  # strict
    assert math.isinf(out["unbounded"][1].params()["u_max"][0])
    # INFINITY of math.h in both precisions (the float build compiles it with -Wdouble-promotion -Werror:
    # tests/test_codegen_compilers.py exports every example in float)
    src = (res.out_dir / f"{res.name}.c").read_text()
    assert "((double)INFINITY),  /* du_max */" in src
    assert render.c_real(math.inf, "float") == "INFINITY" and render.c_real(-math.inf) == "-((double)INFINITY)"
    assert [f.name for f in exporter.LIMIT_FIELDS + exporter.RATE_FIELDS] == list(p)[-4:]


def test_c_closed_loop_of_example2_abc_stays_within_u_max(ex2_abc):
    sc, ctrl, out = ex2_abc
    T = 1.0
    _, det_b = codegen.closed_loop_difference(sc, ctrl, out["bounded"][1], TS, T, out["bounded"][0].manifest)
    unb = sc.replace(u_max=math.inf)
    _, det_u = codegen.closed_loop_difference(unb, ctrl, out["unbounded"][1], TS, T, out["unbounded"][0].manifest)
    # without the bound the command reaches |u| of several hundred (563 over the 20 s); with it, at most u_max
    assert det_u["closed_loop_max_u_c"] > 100 and det_u["closed_loop_clamped"] == 0
    assert det_b["closed_loop_max_u_c"] == 10.0 and det_b["closed_loop_max_u_python"] == 10.0
    assert det_b["closed_loop_clamped"] > T / TS / 2  # a switching loop: on the bound most of the time
    # the Python step under the scenario's limits at the C's own inputs, every sample: the same map
    assert max(det_b["closed_loop_lockstep"].values()) <= 1e-12
    assert det_b["closed_loop_mse_rel"] <= 1e-3
    # the C with the bound against the unbounded Python loop (or vice versa) is another loop
    _, det_x = codegen.closed_loop_difference(unb, ctrl, out["bounded"][1], TS, T, out["bounded"][0].manifest)
    assert det_x["closed_loop_lockstep"]["u"] > 0.5  # relative to max(1, |u|): 10 against hundreds


def test_verify_fails_when_the_c_is_built_with_another_u_max(compiler, tmp_path):
    sc = hysfuzz.examples.get("example1")
    ctrl = sc.controller("iafc")
    good = codegen.export(ctrl, tmp_path / "good", TS, scenario=sc)
    rep = codegen.verify(ctrl, good, scenario=sc, n_points=40, T=0.5)
    assert rep.ok, "\n".join(rep.lines())
    other = codegen.export(ctrl, tmp_path / "other", TS, scenario=sc, u_max=2.0)
    rep = codegen.verify(ctrl, other, scenario=sc, n_points=40, T=0.5)
    assert not rep.ok
    assert rep.signals["default parameters"] > 0.5  # u_max 2 where the scenario says 10
    assert any(s.startswith("closed loop") for s in rep.failed_signals), rep.failed_signals
    assert rep.details["closed_loop_max_u_c"] <= 2.0 < rep.details["closed_loop_max_u_python"]


def test_runtime_limits_clamp_like_python_and_set_params_checks_them(ex2_abc):
    sc, ctrl, out = ex2_abc
    res, c = out["bounded"]
    names = [f["name"] for f in res.manifest["runtime_parameters"]]
    before = c.params()
    for nm in ("u_max", "du_max"):
        for bad in (0.0, -1.0, -math.inf, math.nan):
            assert c.set_params({nm: bad}) == 100 + names.index(nm), (nm, bad)
            for k, old in before.items():
                np.testing.assert_array_equal(c.params()[k], old)
    pts = codegen.random_points(ctrl, 200, seed=4)
    for lim in (ActuatorLimits(3.0, math.inf), ActuatorLimits(math.inf, 400.0), ActuatorLimits(2.0, 900.0)):
        assert c.set_params({"u_max": lim.u_max, "du_max": lim.du_max}) == 0
        f = ctrl.step_function(TS, lim)
        n_clamped = 0
        for i in range(200):
            c.z, c.m, c.u_prev = pts["z"][i], pts["m"][i], pts["u_prev"][i]
            rc, u = c.step(pts["x"][i], pts["r"][i])
            zn, u_ref, mn = f(pts["z"][i], pts["x"][i], pts["r"][i], pts["m"][i], pts["u_prev"][i])
            assert rc == 0 and u == float(u_ref)
            np.testing.assert_allclose(c.z, np.asarray(zn).ravel(), rtol=1e-14, atol=1e-14)
            assert abs(u) <= lim.u_max  # even from a held value outside the bound (the saturation wins)
            if abs(pts["u_prev"][i]) <= lim.u_max:
                assert abs(u - pts["u_prev"][i]) <= lim.du_max * TS * (1 + 1e-15)
            cmd = float(ctrl.step_function(TS)(pts["z"][i], pts["x"][i], pts["r"][i], pts["m"][i])[1])
            n_clamped += u != cmd
        assert n_clamped > 50  # the points exercise the clamp
    assert c.set_params({"u_max": math.inf, "du_max": math.inf}) == 0  # inf: no limit
    c.z, c.m, c.u_prev = pts["z"][0], pts["m"][0], pts["u_prev"][0]
    rc, u = c.step(pts["x"][0], pts["r"][0])
    assert u == float(ctrl.step_function(TS)(pts["z"][0], pts["x"][0], pts["r"][0], pts["m"][0])[1])


def test_freeze_rule_is_compiled_in(compiler, tmp_path):
    sc = hysfuzz.examples.get("example1").replace(adaptation_when_saturated="freeze", u_max=0.5)
    ctrl = sc.controller("iafc")
    res = codegen.export(ctrl, tmp_path / "gen", TS, scenario=sc)
    assert res.manifest["limits"]["adaptation_when_saturated"] == "freeze"
    c = codegen.CompiledController(codegen.compile_library(res, tmp_path / "lib.so", cc=compiler), res.name,
                                   res.manifest)
    pts = codegen.random_points(ctrl, 60, seed=5)
    f = ctrl.step_function(TS, sc.limits)
    frozen = 0
    for i in range(60):
        c.z, c.m, c.u_prev = pts["z"][i], pts["m"][i], pts["u_prev"][i]
        rc, u = c.step(pts["x"][i], pts["r"][i])
        zn, u_ref, _ = f(pts["z"][i], pts["x"][i], pts["r"][i], pts["m"][i], pts["u_prev"][i])
        assert rc == 0 and u == float(u_ref)
        np.testing.assert_allclose(c.z, np.asarray(zn).ravel(), rtol=1e-14, atol=1e-14)
        if abs(u) == 0.5:
            frozen += 1
            np.testing.assert_array_equal(c.z, pts["z"][i])  # no adaptation while clamped
    assert frozen > 10


def test_export_and_cli_refuse_bad_limits_before_writing(tmp_path):
    sc = hysfuzz.examples.get("example1")
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ParameterError, match="u_max"):
            codegen.export(sc.controller("iafc"), tmp_path / "x", TS, scenario=sc, u_max=bad)
        with pytest.raises(ParameterError, match="du_max"):
            codegen.export(sc.controller("iafc"), tmp_path / "x", TS, scenario=sc, du_max=bad)
    assert not (tmp_path / "x").exists()
    r = CliRunner().invoke(main, ["codegen", "example1", "--out", str(tmp_path / "y"), "--u-max", "-1"])
    assert r.exit_code == 2 and "--u-max" in r.output and "u_max" in r.output
    assert not (tmp_path / "y").exists()
    r = CliRunner().invoke(main, ["codegen", "example1", "--out", str(tmp_path / "z"), "--u-max", "4"])
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "z" / "manifest.json").read_text())
    assert m["limits"]["u_max"] == 4.0
    assert [f["default"] for f in m["runtime_parameters"] if f["name"] == "u_max"] == [[4.0]]
    # without a scenario: no limits by default
    res = codegen.export(sc.controller("abc"), tmp_path / "w", TS)
    assert res.manifest["limits"]["u_max"] == "inf" and len(parameters.fields(sc.controller("abc"))) + 4 == len(
        res.manifest["runtime_parameters"])
