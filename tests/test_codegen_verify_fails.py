"""``verify`` must be able to fail (#14 Tests): deliberately wrong C, one fault per compared signal.

Each test copies a correct export, breaks one thing in the C text (a perturbed gain, a wrong z_next, a wrong
direction memory, a float evaluation compared as double...) and checks that ``verify`` says FAILED and names the
signal that differs, and only signals the fault can reach.
"""

from __future__ import annotations

import dataclasses
import re
import shutil

import pytest

import hysfuzz
from hysfuzz import codegen

TS = 1e-3


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    if codegen.find_compiler() is None:
        pytest.skip("no C compiler found (gcc/cc/$CC)")
    sc = hysfuzz.examples.example1()
    ctrl = sc.controller("iafc")
    res = codegen.export(ctrl, tmp_path_factory.mktemp("base") / "gen", TS, scenario=sc)
    return sc, ctrl, res


def _function_body(text: str, index: int) -> tuple[int, int]:
    """Start and end of the body of CasADi's ``casadi_f<index>`` (0: the law, 1: the step)."""
    start = re.search(rf"static int \w*casadi_f{index}\(", text).start()  # CasADi's names carry the prefix
    return start, text.index("\n}\n", start)


def _broken(base, tmp_path, fn: str, change, index: int | None = None):
    sc, ctrl, res = base
    out = tmp_path / "broken"
    shutil.copytree(res.out_dir, out)
    path = out / fn.format(name=res.name)
    text = path.read_text()
    if index is None:
        new = change(text)
    else:
        a, b = _function_body(text, index)
        new = text[:a] + change(text[a:b]) + text[b:]
    assert new != text, "the mutation did not apply"
    path.write_text(new)
    return dataclasses.replace(res, out_dir=out)


def _verify(base, broken):
    sc, ctrl, _ = base
    rep = codegen.verify(ctrl, broken, scenario=sc, n_points=64, T=0.3)
    lines = rep.lines()
    assert not rep.ok and lines[-1].startswith("FAILED"), "\n".join(lines)
    assert any(line.startswith("C equals Python: FAILED") for line in lines)
    return rep


def test_the_unbroken_export_passes(base):
    sc, ctrl, res = base
    rep = codegen.verify(ctrl, res, scenario=sc, n_points=64, T=0.3)
    assert rep.ok and rep.failed_signals == [], "\n".join(rep.lines())


def test_a_perturbed_gain_fails(base, tmp_path):
    # gamma1 of the default parameters 0.1 % off: theta_f's adaptation, so z_next, and the closed loop
    def change(t):
        return re.sub(r"^  ([0-9.e+-]+),  /\* gamma1 \*/", lambda m: f"  {float(m.group(1)) * 1.001!r},  /* gamma1 */",
                      t, flags=re.M)
    rep = _verify(base, _broken(base, tmp_path, "{name}.c", change))
    assert {"default parameters", "step z_next"} <= set(rep.failed_signals) and "law u" not in rep.failed_signals
    assert any(s.startswith("closed loop") for s in rep.failed_signals)


def test_a_wrong_z_next_fails(base, tmp_path):
    def change(t):
        return re.sub(r"(res\[0\]\[3\]=)(w\[\d+\]);", r"\1(\2+1e-9);", t, count=1)
    rep = _verify(base, _broken(base, tmp_path, "{name}_casadi.c", change, index=1))
    assert "step z_next" in rep.failed_signals
    assert {"law u", "step u", "step m_next"}.isdisjoint(rep.failed_signals)
    assert f"differs: {', '.join(rep.failed_signals)}" in "\n".join(rep.lines())


def test_a_wrong_direction_memory_fails(base, tmp_path):
    def change(t):  # s_prev stored with the wrong sign
        return re.sub(r"(res\[2\]\[1\]=)(w\[\d+\]);", r"\1(-\2);", t, count=1)
    rep = _verify(base, _broken(base, tmp_path, "{name}_casadi.c", change, index=1))
    assert "step m_next" in rep.failed_signals and "law u" not in rep.failed_signals


def test_a_wrong_command_fails(base, tmp_path):
    def change(t):
        return re.sub(r"(res\[1\]\[0\]=)(w\[\d+\]);", r"\1(\2*1.000001);", t, count=1)
    rep = _verify(base, _broken(base, tmp_path, "{name}_casadi.c", change, index=1))
    assert "step u" in rep.failed_signals and "step z_next" not in rep.failed_signals


def test_a_wrong_law_fails(base, tmp_path):
    def change(t):
        return re.sub(r"(res\[0\]\[0\]=)(w\[\d+\]);", r"\1(\2+1e-6);", t, count=1)
    rep = _verify(base, _broken(base, tmp_path, "{name}_casadi.c", change, index=0))
    assert rep.failed_signals == ["law u"]  # the step does not use the law function


def test_a_float_evaluation_compared_as_double_fails(base, tmp_path):
    # every intermediate of the step rounded to float, the interface still double
    def change(t):
        return re.sub(r"^(  w\[\d+\]=)(.*);$", r"\1(double)(float)(\2);", t, flags=re.M)
    rep = _verify(base, _broken(base, tmp_path, "{name}_casadi.c", change, index=1))
    assert {"step u", "step z_next"} <= set(rep.failed_signals)
    assert rep.max_rel > 1e-9


def test_a_wrong_initial_state_fails_in_the_closed_loop_only(base, tmp_path):
    # the random points set z themselves: only the closed loop, which starts from <name>_init, can see z(0)
    def change(t):
        a = t.index("_z0[")
        b = t.index("};", a)
        body = re.sub(r"([0-9.]+(?:e[+-]?\d+)?)", lambda m: repr(float(m.group(1)) + 0.01), t[a:b].split("= {", 1)[1])
        return t[:a] + t[a:b].split("= {", 1)[0] + "= {" + body + t[b:]
    rep = _verify(base, _broken(base, tmp_path, "{name}.c", change))
    assert rep.failed_signals and all(s.startswith("closed loop") for s in rep.failed_signals), rep.failed_signals


def test_a_1e_11_relative_difference_fails_at_the_default_tolerance(base, tmp_path):
    """The default tolerance of double is 1e-12 (#23 mutation audit: loosening it to 1e-9 passed every test, each
    injected fault being >= 1e-9). The law's output scaled by 1 + 1e-11: FAILED at the default, and the measured
    difference is that injection (between 1e-12 and 1e-10, so a 1e-10 tolerance passes it)."""
    def change(t):
        return re.sub(r"(res\[0\]\[0\]=)(w\[\d+\]);", r"\1(\2*1.00000000001);", t, count=1)
    broken = _broken(base, tmp_path, "{name}_casadi.c", change, index=0)
    rep = _verify(base, broken)
    assert rep.tolerance == 1e-12 and rep.failed_signals == ["law u"]
    assert 1e-12 < rep.signals["law u"] <= 1.01e-11
    sc, ctrl, _ = base
    loose = codegen.verify(ctrl, broken, scenario=None, n_points=64, tolerance=1e-10)
    assert loose.ok and loose.failed_signals == [], "\n".join(loose.lines())
