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
