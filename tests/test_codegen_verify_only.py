"""``hysfuzz codegen --verify-only DIR`` (#26 item 2): an export folder edited by hand is re-checked against the
scenario and parameters of its manifest; a behavioural change fails, a harmless edit passes, nothing is written."""

from __future__ import annotations

import json
import re
import shutil

import pytest
from click.testing import CliRunner

from hysfuzz.cli import main
from hysfuzz.codegen import pil

ARGS = ["--points", "64", "--T", "0.3"]


@pytest.fixture(scope="module")
def folder(compiler, tmp_path_factory):
    out = tmp_path_factory.mktemp("vo") / "gen"
    r = CliRunner().invoke(main, ["codegen", "example1", "--controller", "abc", "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out


def _copy(folder, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(folder, out)
    return out


def _run(path, *extra):
    return CliRunner().invoke(main, ["codegen", "--verify-only", str(path), *ARGS, *extra])


def _snapshot(path):
    return {p.name: p.read_bytes() for p in sorted(path.iterdir())}


def test_an_untouched_folder_passes_and_is_not_written(folder, tmp_path):
    out = _copy(folder, tmp_path)
    before = _snapshot(out)
    r = _run(out)
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[-1] == "OK" and "nothing written" in r.output
    assert _snapshot(out) == before


def test_a_pragma_and_a_section_attribute_pass(folder, tmp_path):
    out = _copy(folder, tmp_path)
    src = out / "example1_abc.c"
    text = src.read_text()
    new = text.replace("int example1_abc_step(example1_abc_t* c,",
                       '__attribute__((section(".text.control"))) int example1_abc_step(example1_abc_t* c,', 1)
    new = new.replace("#include <math.h>\n", "#include <math.h>\n#pragma GCC diagnostic push\n", 1) + \
        "#pragma GCC diagnostic pop\n"
    assert new.count(".text.control") == 1 and "#pragma GCC diagnostic pop" in new
    src.write_text(new)
    r = _run(out)
    assert r.exit_code == 0, r.output


def test_an_edited_constant_fails(folder, tmp_path):
    out = _copy(folder, tmp_path)
    src = out / "example1_abc.c"  # the default adaptation gain gamma, 0.1 % off
    text = src.read_text()
    new = re.sub(r"^  ([0-9.e+-]+),  /\* gamma \*/", lambda m: f"  {float(m.group(1)) * 1.001!r},  /* gamma */", text,
                 flags=re.M)
    assert new != text
    src.write_text(new)
    r = _run(out)
    assert r.exit_code == 1, r.output
    assert r.output.splitlines()[-1].startswith("FAILED") and "default parameters" in r.output


def test_refusals_are_one_line_and_exit_2(folder, tmp_path):
    r = _run(tmp_path)  # no manifest
    assert r.exit_code == 2 and "manifest.json" in r.output
    out = _copy(folder, tmp_path)
    m = json.loads((out / "manifest.json").read_text())
    m["provenance"]["controller_sha256"] = "0" * 64  # another design than the one built from the manifest
    (out / "manifest.json").write_text(json.dumps(m))
    r = _run(out)
    assert r.exit_code == 2 and "not the one" in r.output
    r = CliRunner().invoke(main, ["codegen", "example1", "--verify-only", str(out)])
    assert r.exit_code == 2 and "takes no EXAMPLE" in r.output
    r = CliRunner().invoke(main, ["codegen", "example1"])
    assert r.exit_code == 2 and "--out" in r.output


@pytest.mark.skipif(pil.pil_missing() is not None, reason=f"processor-in-the-loop: {pil.pil_missing()}")
def test_verify_only_with_the_target(compiler, tmp_path):
    out = tmp_path / "gen"
    r = CliRunner().invoke(main, ["codegen", "example1", "--precision", "float", "--out", str(out)])
    assert r.exit_code == 0, r.output
    r = _run(out, "--target", "cortex-m4f")
    assert r.exit_code == 0, r.output
    assert any(line.startswith("target u against") for line in r.output.splitlines())
