"""Provenance, measured figures and processor-in-the-loop of the C export (#14 items 6, 7, 10)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import hysfuzz
from hysfuzz import codegen
from hysfuzz.cli import main
from hysfuzz.codegen import pil

TS = 1e-3


def test_manifest_and_banner_say_where_the_code_comes_from(tmp_path):
    sc = hysfuzz.examples.example1()
    res = codegen.export(sc.controller("abc"), tmp_path / "a", TS, scenario=sc)
    pv = res.manifest["provenance"]
    import platform

    import casadi

    assert pv["python_version"] == platform.python_version() and pv["numpy_version"] == np.__version__
    assert pv["casadi_version"] == casadi.__version__
    assert pv["invocation"].startswith("hysfuzz.codegen.export(<AdaptiveBackstepping 'abc'>")
    root = Path(hysfuzz.__file__).resolve().parents[1]
    if (root / ".git").exists():
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert pv["git_commit"].split("+")[0] == head.strip()
    banner = (res.out_dir / f"{res.name}.c").read_text().split("*/")[0]
    assert f"Scenario specification SHA-256: {pv['scenario_sha256']}" in banner and "Call: hysfuzz.codegen" in banner
    assert pv["scenario_sha256"] == sc.key and pv["controller_sha256"] == sc.controller("abc").key  # value keys
    # the hash is the scenario's: the same under another name, another one for another x0
    other = codegen.export(sc.controller("abc"), tmp_path / "b", TS, "ctl", scenario=sc)
    assert other.manifest["provenance"]["scenario_sha256"] == pv["scenario_sha256"]
    moved = sc.replace(x0=[0.31, 0.0])
    assert codegen.export(moved.controller("abc"), tmp_path / "c", TS, scenario=moved).manifest[
        "provenance"]["scenario_sha256"] != pv["scenario_sha256"]


def test_cli_records_its_command_line(tmp_path, monkeypatch):
    out = tmp_path / "g"
    args = ["codegen", "example1", "--out", str(out), "--precision", "float"]
    monkeypatch.setattr("sys.argv", ["hysfuzz", *args])
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    m = json.loads((out / "manifest.json").read_text())
    assert m["provenance"]["invocation"] == f"hysfuzz codegen example1 --out {out} --precision float"
    assert m["precision"] == "float"


def test_verify_measures_size_stack_memory_and_time_and_records_them(tmp_path):
    if codegen.find_compiler() is None:
        pytest.skip("no C compiler found")
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    res = codegen.export(ctrl, tmp_path / "g", TS, scenario=sc)
    rep = codegen.verify(ctrl, res, scenario=sc, n_points=20, T=0.05)
    me = rep.details["measured"]
    lib = codegen.compile_library(res, tmp_path / "lib.so")
    c = codegen.CompiledController(lib, res.name, res.manifest)
    assert me["instance_bytes"] == c.instance_bytes and me["work_bytes"] == c.work_bytes
    assert me["host_object_bytes"]["data"] == 0 and me["host_object_bytes"]["bss"] == 0
    assert me["host_object_bytes"]["text"] > 1000 and 16 <= me["host_stack_step_bytes"] < 10_000
    assert me["ns_per_step"] > 0
    assert json.loads((res.out_dir / "manifest.json").read_text())["measured"] == me
    assert any(line.startswith("measured on this host: code ") for line in rep.lines())


def test_cli_target_needs_verify(tmp_path):
    r = CliRunner().invoke(main, ["codegen", "example1", "--out", str(tmp_path / "g"), "--target", "cortex-m4f"])
    assert r.exit_code == 2 and "--verify" in r.output
    assert not (tmp_path / "g").exists()


@pytest.mark.skipif(pil.pil_missing() is not None, reason=f"processor-in-the-loop: {pil.pil_missing()}")
def test_processor_in_the_loop_on_emulated_cortex_m4f(tmp_path):
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    res = codegen.export(ctrl, tmp_path / "g", TS, scenario=sc, precision="float")
    rep = codegen.verify(ctrl, res, scenario=sc, n_points=20, T=0.5, target="cortex-m4f")
    p = rep.details["pil"]
    assert rep.ok, "\n".join(rep.lines())
    assert p["samples"] == p["host_samples"] == 501 and p["max_rel_y"] <= 1e-5
    assert 0 < p["u_sensitivity"] and p["max_rel_u"] <= p["u_tolerance"] < 1e-3  # u judged, the honest target passes
    assert p["code_bytes"]["text"] > 1000 and p["code_bytes"]["data"] == 0 and p["code_bytes"]["bss"] == 0
    assert 1000 < p["instructions_per_step"] < 100_000 and p["stack_step_bytes"] > 0
    assert any(line.startswith("target cortex-m4f") for line in rep.lines())


@pytest.mark.skipif(pil.pil_missing() is not None, reason=f"processor-in-the-loop: {pil.pil_missing()}")
def test_an_error_that_exists_only_on_the_target_fails(tmp_path):
    # #26 item 1: u off by 1e-3 relative, compiled only into the target build (HYSFUZZ_PIL_TARGET); y alone
    # (1e-3 tolerance) does not see it, u judged sample by sample against eps x the loop's sensitivity does
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    res = codegen.export(ctrl, tmp_path / "g", TS, scenario=sc, precision="float")
    src = res.out_dir / f"{res.name}.c"
    text = src.read_text()
    hook = "  c->u_prev = u_new;\n"
    assert text.count(hook) == 1
    src.write_text(text.replace(hook, "#ifdef HYSFUZZ_PIL_TARGET\n  u_new = u_new + u_new * 1e-3F;\n#endif\n" + hook))
    rep = codegen.verify(ctrl, res, scenario=sc, n_points=20, T=0.5, target="cortex-m4f")
    p = rep.details["pil"]
    assert p["max_rel_y"] <= rep.closed_loop_tolerance  # the output alone passes
    assert not rep.ok and "target u" in rep.failed_signals and rep.lines()[-1].startswith("FAILED")
    assert p["max_rel_u"] > 10 * p["u_tolerance"]
    assert p["u_tolerance"] == pil.U_ULPS * p["epsilon"] * max(p["u_sensitivity"], 1.0)
    assert p["epsilon"] == float(np.finfo(np.float32).eps)
    assert any("sensitivity" in line and line.startswith("target u") for line in rep.lines())
