"""Every verb's plain-text output, for every kind of scenario (#23, section 1), and --out only after it succeeded.

The kinds: a bounded example (example1, u_max = 10), the same without its bound (``--u-max inf``), the user's own
file of the own-plant guide (tests/data/cubic_plant.py: no bound, u_max = inf) and a ``package.module:build`` of a
module made here on sys.path. Each verb's text is checked against its ``--json`` (the same numbers, written by
:mod:`hysfuzz._text`): a bound that is absent reads ``none``, nothing reads ``None`` or ``nan``.
"""

from __future__ import annotations

import json
import math
import re
import textwrap
from pathlib import Path

import pytest
from adversarial_helpers import listing, strict_json
from cli_helpers import invoke

from hysfuzz.cli import base

CUBIC = str(Path(__file__).resolve().parent / "data" / "cubic_plant.py")
MODULE = "hysfuzz_test_own_plants"  # made by the fixture below


@pytest.fixture(autouse=True)
def own_module(tmp_path_factory, monkeypatch):
    """``hysfuzz_test_own_plants:build``, an importable module: example 1 without its bound, 0.2 s."""
    d = tmp_path_factory.mktemp("mods")
    (d / f"{MODULE}.py").write_text(textwrap.dedent("""
        import math

        from hysfuzz.examples import example1


        def build():
            return example1().replace(u_max=math.inf, T=0.2, name="modplant")
    """))
    monkeypatch.syspath_prepend(str(d))


#: kind -> (scenario spec, extra arguments, the bound the run has: None for none)
KINDS = {
    "bounded": ("example1", [], 10.0),
    "unbounded": ("example1", ["--u-max", "inf"], None),
    "own_file": (f"{CUBIC}:build", [], None),
    "module": (f"{MODULE}:build", [], None),
}


def _clean(text: str) -> None:
    text = text.replace("invalid measurement (NaN) held", "")  # the check's name, not a value
    assert "Traceback" not in text
    assert not re.search(r"\bNone\b", text), text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE), text


def _both(args: list[str]) -> tuple[str, dict]:
    """The text and the JSON of one command (both must succeed)."""
    t = invoke(args)
    assert t.exit_code == 0, (t.stdout, t.stderr, t.exception)
    j = invoke([*args, "--json"])
    assert j.exit_code == 0, (j.stdout, j.stderr, j.exception)
    _clean(t.stdout)
    return t.stdout, strict_json(j.stdout)


# ------------------------------------------------------------------------------------------------ the writer
def test_num_and_bound_write_missing_infinite_and_nan_as_words():
    from hysfuzz._text import bound, complex_num, num

    assert num(None) == "n/a" and num(None, missing="not given") == "not given"
    assert num(float("nan")) == "NaN" and num(float("nan"), nan="n/a", width=5) == "  n/a"
    assert (num(math.inf), num(-math.inf)) == ("inf", "-inf")
    assert num(0.000343841, ".4e") == "3.4384e-04" and num(3, "g") == "3" and num(2.5, ".3f", width=7) == "  2.500"
    assert bound(None) == "none" and bound(math.inf) == "none" and bound(10.0) == "10" and bound(-math.inf) == "-inf"
    assert bound(float("nan")) == "NaN"  # never hidden as "none"
    assert complex_num(-1 + 2j) == "-1 + 2j" and complex_num(-1 - 2j) == "-1 - 2j" and complex_num(-3) == "-3"
    for bad in (True, "1", [1.0]):
        with pytest.raises(TypeError, match="real number or None"):
            num(bad)


# ------------------------------------------------------------------------------------------------ run
@pytest.mark.parametrize("kind", list(KINDS))
def test_run_text(kind):
    spec, extra, u_max = KINDS[kind]
    text, d = _both(["run", spec, *extra, "--mode", "sampled", "--T", "0.2"])
    assert d["u_max"] == u_max
    lines = text.splitlines()
    assert lines[0] == f"{d['example']} / iafc, sampled mode, 0-0.2 s, dt = 0.001 s"
    assert lines[1].startswith(f"MSE (0-0.2 s):  {d['mse']:.4e}   ")
    assert lines[1].endswith("not given") == (d["paper_mse"] is None)
    assert lines[2] == "MSE (1-0.2 s):  -"  # T < 1 s: there is no MSE after 1 s
    want_bound = "none" if u_max is None else f"{u_max:g}"
    assert lines[3] == (f"max |u|:  {d['max_abs_u']:.4g} (u_max = {want_bound})   reversals of u per 20 s: "
                        f"{d['reversals']:.4g}")
    assert lines[4].startswith("wall time:  ") and len(lines) == 5


@pytest.mark.parametrize("spec", [f"{CUBIC}:build", "example1 --u-max inf"])
def test_the_issues_run_commands_print_and_write(spec, tmp_path):
    """#23: ``run my_plant.py:build`` and ``run example1 --u-max inf`` crashed in the text (exit 1) after writing
    --out; now the text is complete and the files are written."""
    out = tmp_path / "r"
    r = invoke(["run", *spec.split(), "--mode", "sampled", "--T", "0.2", "--out", str(out)])
    assert r.exit_code == 0, (r.stdout, r.stderr, r.exception)
    assert "(u_max = none)" in r.stdout and r.stdout.count("wrote ") == 6
    assert len(listing(out)) == 6


def test_the_own_plant_guides_file_runs_with_its_text(tmp_path, monkeypatch):
    """The first command of docs/guide/own-plant.md on the guide's own my_plant.py (its first Python block)."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "guide" / "own-plant.md").read_text()
    code = re.search(r"```python\n(.*?)```", page, re.S).group(1)
    (tmp_path / "my_plant.py").write_text(code)
    monkeypatch.chdir(tmp_path)
    r = invoke(["run", "my_plant.py:build", "--mode", "sampled", "--T", "0.2"])
    assert r.exit_code == 0, (r.stdout, r.stderr, r.exception)
    _clean(r.stdout)
    assert r.stdout.startswith("cubic / iafc, sampled mode, 0-0.2 s") and "(u_max = none)" in r.stdout


# ------------------------------------------------------------------------------------------------ design
@pytest.mark.parametrize("kind", ["bounded", "own_file", "module"])
def test_design_scenario_text(kind):
    spec = KINDS[kind][0]
    text, d = _both(["design", "--scenario", spec])
    lines = text.splitlines()
    assert lines[0] == f"{d['scenario']} / iafc: k = [{', '.join(f'{v:g}' for v in d['k'])}]"
    lo, hi = d["g_range"]
    assert f"g over the g-basis span and t in [0, T]: [{lo:.4g}, {hi:.4g}]" in lines
    slow = d["speeds"]["slowest_pole"]
    assert f"slowest error pole: {slow:.4g} 1/s (time constant {1 / slow:.4g} s)" in lines
    for name, c in d["checks"].items():
        assert f"{'ok  ' if c['ok'] else 'FAIL'} {name}: {c['message']}" in lines


def test_design_gains_text():
    text, d = _both(["design", "--poles", "-1+2j", "-1-2j"])
    assert text.splitlines()[:3] == ["k = [2, 5]", "error polynomial (15): s^2 + 2 s + 5",
                                     "error poles: -1 - 2j, -1 + 2j"]
    assert d["k"] == [2.0, 5.0]


# ------------------------------------------------------------------------------------------------ codegen
@pytest.mark.parametrize("kind", list(KINDS))
def test_codegen_text(kind, tmp_path):
    spec, extra, u_max = KINDS[kind]
    t = invoke(["codegen", spec, *extra, "--out", str(tmp_path / "t")])
    assert t.exit_code == 0, (t.stdout, t.stderr, t.exception)
    _clean(t.stdout)
    j = invoke(["codegen", spec, *extra, "--out", str(tmp_path / "j"), "--json"])
    d = strict_json(j.stdout)
    lines = t.stdout.splitlines()
    files = d["files"]
    assert lines[0] == f"wrote {len(files)} files to {tmp_path / 't'}: {', '.join(files)}"
    st = d["sizes"]["step"]
    assert lines[1].startswith(f"step work arrays: sz_w={st['sz_w']} reals, sz_iw={st['sz_iw']}, ")
    assert lines[2] == f"build: cd {tmp_path / 't'} && make" and len(lines) == 3
    assert listing(tmp_path / "t") == sorted(files)
    limits = json.loads((tmp_path / "t" / "manifest.json").read_text())["limits"]
    assert limits["u_max"] == ("inf" if u_max is None else u_max)


def test_codegen_verify_text_of_an_unbounded_scenario(tmp_path):
    out = tmp_path / "g"
    r = invoke(["codegen", "example1", "--u-max", "inf", "--out", str(out), "--verify", "--points", "20",
                "--T", "0.05"])
    assert r.exit_code == 0, (r.stdout, r.stderr, r.exception)
    _clean(r.stdout)
    assert "C equals Python: OK" in r.stdout and "samples on an actuator limit: 0" in r.stdout
    assert "measured" in json.loads((out / "manifest.json").read_text())  # verify's figures, in the committed folder


# ------------------------------------------------------------------------------------------------ study
@pytest.mark.parametrize("kind", ["bounded", "own_file", "module"])
def test_study_text(kind, tmp_path):
    spec = KINDS[kind][0]
    args = ["study", "hysteresis", "--scenario", spec, "--mode", "sampled", "--T", "0.2", "--no-compensation",
            "--quiet"]
    t = invoke([*args, "--out", str(tmp_path / "t")])
    assert t.exit_code == 0, (t.stdout, t.stderr, t.exception)
    _clean(t.stdout)
    d = strict_json((tmp_path / "t" / "hysteresis_study.json").read_text())  # what --json prints
    lines = t.stdout.splitlines()
    assert lines[0] == (f"{d['scenario']}, T = 0.2 s; controllers designed for the backlash-like model "
                        f"(c = {d['c']:g}, d = {d['d']:g})")
    for run in d["runs"]:
        row = next(ln for ln in lines if ln.split()[:3] == [run["model"], run["controller"], run["mode"]])
        assert (f"{run['mse']:.4e}" if run["status"] == "ok" else "failed") in row
    assert lines[-1] == f"figures and table written to {tmp_path / 't'}/"


# ------------------------------------------------------------------------------------------------ reproduce
@pytest.mark.parametrize("kind", ["bounded", "unbounded"])
def test_reproduce_text(kind, tmp_path):
    out = tmp_path / "t"
    t = invoke(["reproduce", "--mode", "sampled", "--T", "0.2", "--quiet", *KINDS[kind][1], "--out", str(out)])
    assert t.exit_code == 0, (t.stdout, t.stderr, t.exception)
    _clean(t.stdout)
    d = strict_json((out / "summary.json").read_text())  # what --json prints
    lines = t.stdout.splitlines()
    for rec in d["records"]:
        row = next(ln for ln in lines if ln.startswith(f"| {rec['example']} | {rec['controller']} |"))
        assert f"| {rec['mse']:.4e} |" in row if rec["status"] == "ok" else "| failed" in row
        assert rec["u_max"] == (None if kind == "unbounded" else 10.0)
    assert ("Without the input bound (u_max = inf):" in lines) == (kind == "bounded")  # the table beside it
    assert lines[-1].startswith(f"wrote {len(d['files'])} files into {out} in ")


# ------------------------------------------------------------------------------------------------ --out after success
def _broken_render(self, obj, lines):
    raise RuntimeError("the summary failed")


@pytest.mark.parametrize("verb", ["run", "codegen", "study", "reproduce"])
def test_a_failing_summary_leaves_no_out_files(verb, tmp_path, monkeypatch):
    """The summary is rendered before --out's files are moved into place: when it fails, nothing is written."""
    out = tmp_path / "o"
    args = {"run": ["run", "example1", "--mode", "sampled", "--T", "0.2"],
            "codegen": ["codegen", "example1"],
            "study": ["study", "hysteresis", "--mode", "sampled", "--T", "0.2", "--no-compensation", "--quiet"],
            "reproduce": ["reproduce", "--mode", "sampled", "--T", "0.2", "--quiet"]}[verb]
    monkeypatch.setattr(base.Summary, "render", _broken_render)
    r = invoke([*args, "--out", str(out)])
    assert r.exit_code != 0 and isinstance(r.exception, RuntimeError), (r.stdout, r.stderr)
    assert listing(tmp_path) == []  # no folder, no staging folder, no lock


def test_a_failing_summary_leaves_an_existing_out_as_it_was(tmp_path, monkeypatch):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    monkeypatch.setattr(base.Summary, "render", _broken_render)
    r = invoke(["run", "example1", "--mode", "sampled", "--T", "0.2", "--out", str(out)])
    assert r.exit_code != 0
    assert listing(tmp_path) == ["o", "o/keep.txt"] and (out / "keep.txt").read_text() == "mine"


def test_the_verify_report_labels_a_number_that_could_not_be_computed():
    """A closed loop that produced no finite sample has max |u| NaN: the report says NaN, never "nan" or a crash."""
    from hysfuzz.codegen import VerifyReport

    nan = float("nan")
    rep = VerifyReport(precision="double", n_points=5, law_max_abs=0.0, step_u_max_abs=0.0, step_z_max_abs=0.0,
                       step_m_max_abs=0.0, max_rel=0.0, closed_loop_max_abs=0.0, closed_loop_max_rel=0.0,
                       closed_loop_T=0.01, invalid_input_ok=True, tolerance=1e-12, compiler="cc",
                       details={"closed_loop_status": "failed", "closed_loop_t_end": 0.0, "closed_loop_samples": 1,
                                "closed_loop_message": "diverged", "closed_loop_clamped": 0,
                                "closed_loop_max_u_c": nan, "closed_loop_max_u_python": nan,
                                "closed_loop_mse_c": nan, "closed_loop_mse_python": nan,
                                "closed_loop_mse_rel": nan, "measured": {"instance_bytes": 1, "work_bytes": 1}})
    text = "\n".join(rep.lines())
    assert "closed loop max |u|: C NaN, Python NaN" in text
    assert "tracking MSE of the closed loop: C (double) NaN, Python (double) NaN" in text
    assert "n/a ns per step" in text
    assert not re.search(r"\bnan\b", text) and "None" not in text  # Python's own spelling never shows
