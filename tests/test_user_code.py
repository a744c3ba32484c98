"""The user's code, run by the one loader (hysfuzz.scenario_loader.user_code) for every verb (#23, section 3).

What it prints goes to stderr (``--json`` stays one JSON object); ``sys.exit()`` in it is a one-line error naming
the file (exit 2); Ctrl-C exits 130 with one line; a scenario file imports a module beside it, as a script does,
and two files with a same-named sibling in two folders each get their own; ``sys.path`` is restored.
"""

from __future__ import annotations

import json
import sys
import textwrap

import pytest
from cli_helpers import assert_cli_error, invoke

from hysfuzz.errors import UserCodeError
from hysfuzz.scenario_loader import load_builder, load_scenario

PRINTS = """
    print("loading my scenario")
    from hysfuzz.examples import example1


    def build():
        print("building my scenario")
        return example1().replace(T=0.2)
"""


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def printing_module(tmp_path, monkeypatch):
    _write(tmp_path / "mods" / "hysfuzz_test_printing.py", PRINTS)
    monkeypatch.syspath_prepend(str(tmp_path / "mods"))
    sys.modules.pop("hysfuzz_test_printing", None)
    yield "hysfuzz_test_printing:build"
    sys.modules.pop("hysfuzz_test_printing", None)


# ------------------------------------------------------------------------------------------------ stdout
@pytest.mark.parametrize("verb", ["run", "design", "codegen"])
@pytest.mark.parametrize("kind", ["file", "module"])
def test_what_the_users_code_prints_goes_to_stderr(verb, kind, tmp_path, printing_module):
    spec = f"{_write(tmp_path / 'printing.py', PRINTS)}:build" if kind == "file" else printing_module
    args = {"run": ["run", spec, "--mode", "sampled", "--T", "0.2"], "design": ["design", "--scenario", spec],
            "codegen": ["codegen", spec, "--out", str(tmp_path / "g")]}[verb]
    r = invoke([*args, "--json"])
    assert r.exit_code == 0, (r.stdout, r.stderr, r.exception)
    d = json.loads(r.stdout)  # the whole of stdout is the one JSON object
    assert isinstance(d, dict) and r.stdout.count("\n") == 1
    assert "loading my scenario" in r.stderr and "building my scenario" in r.stderr


def test_printing_in_the_library_goes_to_stderr_too(tmp_path, capsys):
    load_scenario(str(_write(tmp_path / "printing.py", PRINTS)))
    out, err = capsys.readouterr()
    assert out == "" and "loading my scenario" in err and "building my scenario" in err


# ------------------------------------------------------------------------------------------------ SystemExit
@pytest.mark.parametrize("where, line", [("load", 3), ("build", 7)])
@pytest.mark.parametrize("code", ["0", "3", "'bye'", ""])
def test_sys_exit_in_the_users_code_is_a_one_line_error(tmp_path, where, line, code):
    text = f"""
        import sys
        {'sys.exit(' + code + ')' if where == 'load' else ''}


        def build():
            sys.exit({code})
    """
    f = _write(tmp_path / "exits.py", text)
    msg = assert_cli_error(["run", f"{f}:build"], f"{f}:{line}: SystemExit", "sys.exit(")
    assert "a scenario must return a Scenario or raise" in msg
    with pytest.raises(UserCodeError, match="SystemExit"):
        load_scenario(f"{f}:build")


def test_sys_exit_while_importing_a_module_is_an_error_too(tmp_path, monkeypatch):
    _write(tmp_path / "mods" / "hysfuzz_test_exits.py", "import sys\nsys.exit(0)\n")
    monkeypatch.syspath_prepend(str(tmp_path / "mods"))
    assert_cli_error(["design", "--scenario", "hysfuzz_test_exits:build"], "hysfuzz_test_exits.py:2: SystemExit",
                     "(while importing hysfuzz_test_exits)")


# ------------------------------------------------------------------------------------------------ Ctrl-C
@pytest.mark.parametrize("verb", ["run", "design", "codegen", "study"])
def test_ctrl_c_exits_130_with_one_line(tmp_path, verb):
    f = _write(tmp_path / "intr.py", "def build():\n    raise KeyboardInterrupt\n")
    args = {"run": ["run", str(f)], "design": ["design", "--scenario", str(f)],
            "codegen": ["codegen", str(f), "--out", str(tmp_path / "g")],
            "study": ["study", "hysteresis", "--scenario", str(f), "--out", str(tmp_path / "s")]}[verb]
    r = invoke(args)
    assert r.exit_code == 130, (r.exit_code, r.stdout, r.stderr)
    want = "hysfuzz study hysteresis" if verb == "study" else f"hysfuzz {verb}"
    assert r.stderr.splitlines() == [f"{want}: interrupted"] and r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["intr.py"]


# ------------------------------------------------------------------------------------------------ siblings
def _plant(folder, value):
    _write(folder / "my_stage.py", f"T = {value}\n")
    return _write(folder / "plant.py", """
        import my_stage
        from hysfuzz.examples import example1


        def build():
            import my_stage as again  # a lazy import in build() gets the sibling too

            assert again is my_stage
            return example1().replace(T=my_stage.T)
    """)


def test_a_scenario_file_imports_the_module_beside_it_and_sys_path_is_restored(tmp_path):
    before = list(sys.path)
    f = _plant(tmp_path / "a", 0.25)
    assert load_scenario(str(f)).T == 0.25
    assert sys.path == before
    r = invoke(["run", str(f), "--mode", "sampled", "--json"])
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["T"] == 0.25


def test_two_files_with_a_same_named_sibling_each_get_their_own(tmp_path):
    fa, fb = _plant(tmp_path / "a", 0.25), _plant(tmp_path / "b", 0.5)
    ba, bb = load_builder(str(fa)), load_builder(str(fb))
    assert (ba().T, bb().T, ba().T) == (0.25, 0.5, 0.25)  # interleaved calls too
    assert sys.modules["my_stage"].T == 0.25  # the first import stays under the name; b's is set aside again


def test_a_module_of_the_same_name_elsewhere_does_not_shadow_the_sibling(tmp_path, monkeypatch):
    _write(tmp_path / "elsewhere" / "my_stage.py", "T = 99.0\n")
    monkeypatch.syspath_prepend(str(tmp_path / "elsewhere"))
    import my_stage  # e.g. from the working directory

    assert my_stage.T == 99.0
    assert load_scenario(str(_plant(tmp_path / "a", 0.25))).T == 0.25
    assert sys.modules["my_stage"] is my_stage  # put back afterwards


@pytest.fixture(autouse=True)
def _forget_my_stage():
    yield
    sys.modules.pop("my_stage", None)


def test_builds_on_several_threads_restore_stdout_and_sys_path(tmp_path, capsys):
    """A sweep builds its runs on threads: the process-wide stdout and sys.path come back as they were."""
    from concurrent.futures import ThreadPoolExecutor

    f = _plant(tmp_path / "a", 0.25)
    _write(tmp_path / "a" / "plant.py", (tmp_path / "a" / "plant.py").read_text().replace(
        "def build():", "def build():\n    print('building')"))
    b = load_builder(str(f))
    out_before, path_before = sys.stdout, list(sys.path)
    with ThreadPoolExecutor(8) as pool:
        Ts = list(pool.map(lambda _: b().T, range(32)))
    assert Ts == [0.25] * 32
    assert sys.stdout is out_before and sys.path == path_before
    out, err = capsys.readouterr()
    assert out == "" and err.count("building") == 32
