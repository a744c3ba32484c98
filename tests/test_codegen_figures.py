"""docs/codegen.md's figures table is generated from a run (benchmarks/codegen_cost.py): it must agree with the
exporter (n_z, n_p, sz_w, instance bytes of ``<name>_t``) for every controller of every example (#14 item 6)."""

from __future__ import annotations

import ctypes
import platform
from pathlib import Path

import pytest

import hysfuzz
from hysfuzz import codegen
from hysfuzz.codegen.ctypes_wrapper import instance_struct

PAGE = Path(__file__).resolve().parents[1] / "docs" / "codegen.md"
BEGIN, END = "<!-- BEGIN codegen-figures", "<!-- END codegen-figures -->"


def _table(text: str) -> dict[tuple[str, str, str], list[str]]:
    block = text[text.index(BEGIN) : text.index(END)]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in block.splitlines()
            if line.startswith("| example") and not line.startswith("| example |")]
    return {(r[0], r[1], r[2]): r for r in rows}


@pytest.fixture(scope="module")
def exporter_figures(tmp_path_factory):
    out = {}
    for ex, fn in hysfuzz.examples.EXAMPLES.items():
        sc = fn()
        for cname, ctrl in sc.controllers.items():
            for prec in codegen.PRECISIONS:
                d = tmp_path_factory.mktemp(f"{ex}_{cname}_{prec}")
                res = codegen.export(ctrl, d / "g", 1e-3, scenario=sc, precision=prec)
                state, _ = instance_struct(res.manifest)
                out[(ex, cname, prec)] = [str(ctrl.n_states), str(res.sizes["n_params"]),
                                          str(res.sizes["step"]["sz_w"]), f"{ctypes.sizeof(state)} B"]
    return out


def _disagreements(text: str, figures: dict) -> list[str]:
    table = _table(text)
    bad = [f"{key}: not in the page" for key in figures if key not in table]
    x86_64 = platform.machine() in ("x86_64", "AMD64")
    for key, want in figures.items():
        if key in table:
            got = table[key][3:7]
            n = 4 if x86_64 else 3  # the instance bytes are x86-64's (LP64)
            if got[:n] != want[:n]:
                bad.append(f"{key}: page {got[:n]}, exporter {want[:n]}")
    return bad


def test_page_table_agrees_with_the_exporter(exporter_figures):
    text = PAGE.read_text()
    assert _disagreements(text, exporter_figures) == []
    table = _table(text)
    assert len(table) == len(exporter_figures) == 12
    for key, row in table.items():  # every controller passes in double and float
        # with the examples' bound u_max = 10 every loop runs to the end (unbounded, example 3's ABC diverges)
        assert row[-1] == "OK", key


def test_a_page_that_disagrees_is_caught(exporter_figures):
    text = PAGE.read_text()
    row = "| example1 | iafc | double | 34 |"
    assert row in text
    assert _disagreements(text.replace(row, "| example1 | iafc | double | 35 |"), exporter_figures)
    key = ("example2", "abc", "float")
    wrong = " | ".join(_table(text)[key][:5]) + " | 99 |"
    assert _disagreements(text.replace(" | ".join(_table(text)[key][:6]) + " |", wrong), exporter_figures)


PIL_BEGIN, PIL_END = "<!-- BEGIN pil-figures", "<!-- END pil-figures -->"
PIL_CASE = ("example1", "iafc", "float")
_PIL_PATTERN = (r"over 20 s \((\d+) samples[^)]*\): the target's y equals the host float build's to ([0-9.e+-]+) "
                r"\(relative\), u to ([0-9.e+-]+) \(largest difference\).*?first difference is at sample (\d+)\)")


def _pil_stated(text: str) -> tuple[str, ...] | None:
    import re

    block = text[text.index(PIL_BEGIN) : text.index(PIL_END)]
    m = re.search(_PIL_PATTERN, block, re.S)
    return m.groups() if m else None


def _pil_expected(p: dict) -> tuple[str, ...]:
    return (str(p["samples"]), f"{p['max_rel_y']:.1e}", f"{p['max_abs_u']:.1e}", str(p["first_difference"]))


@pytest.fixture(scope="module")
def pil_run(tmp_path_factory):
    from hysfuzz.codegen import pil

    missing = pil.pil_missing()
    if missing is not None:
        pytest.skip(f"no processor-in-the-loop tools: {missing}")
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    d = tmp_path_factory.mktemp("pil_page")
    res = codegen.export(ctrl, d / "g", 1e-3, scenario=sc, precision="float")
    rep = codegen.verify(ctrl, res, scenario=sc, n_points=20, target="cortex-m4f")
    return rep.details["pil"]


def test_the_pil_sentence_is_a_fresh_runs(pil_run):
    # docs/codegen.md's processor-in-the-loop numbers (example 1's float IAFC on the emulated Cortex-M4F, 20 s)
    assert not pil_run["bit_equal"] and pil_run["first_difference"] is not None
    assert _pil_stated(PAGE.read_text()) == _pil_expected(pil_run)


def test_a_stale_pil_sentence_is_caught(pil_run):
    text = PAGE.read_text()
    want = _pil_expected(pil_run)
    stale = text.replace(f"at sample {want[3]})", f"at sample {int(want[3]) + 1})")
    assert stale != text and _pil_stated(stale) != want
    assert _pil_stated(text.replace(f"u to {want[2]}", "u to 1.0e-04")) != want or want[2] == "1.0e-04"


def test_the_m4f_stack_high_water_marks_are_a_fresh_runs(pil_run, tmp_path):
    # #26 item 5: the page's M4F stack of example 1's float IAFC is the high-water mark measured on the target
    # (the stack painted before each step of the 20-s closed loop), at -O2 (verify's run) and at -Os
    from hysfuzz.codegen import pil

    sc = hysfuzz.examples.example1()
    res = codegen.export(sc.controller("iafc"), tmp_path / "g", 1e-3, scenario=sc, precision="float")
    hw_o2, hw_os = pil_run["stack_high_water_bytes"], pil.stack_high_water(res, sc, tmp_path / "b", sc.T, "-Os")
    assert hw_o2 is not None and hw_os is not None
    # the step's own frames (wrapper and CasADi entry, from -fstack-usage) are on the stack together: a lower bound
    assert hw_o2 >= pil_run["stack_frames_step_min"] > 0
    row = _table(PAGE.read_text())[PIL_CASE]
    assert row[11:13] == [f"{hw_o2} B", f"{hw_os} B"], row
