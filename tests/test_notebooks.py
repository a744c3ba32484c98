"""Execute every notebook in ``notebooks/`` (issue #6): a notebook that no longer runs is a failing test.

The notebooks are stored without outputs; each is executed top to bottom by nbclient in a fresh
``python3`` kernel (ipykernel), in a temporary working directory so that nothing is written into the
repository, with this source tree first on the kernel's path (tools/notebook_runner.py). They run once per
session (the ``executed_notebooks`` fixture of tests/conftest.py), and the docs build renders those executed
copies (#17). New notebooks are picked up by the glob.
"""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def test_notebooks_exist():
    assert [p.name for p in NOTEBOOKS][:6] == [
        "01_hysteresis.ipynb", "02_design_checks.ipynb", "03_iafc_example1.ipynb", "04_comparison.ipynb",
        "05_codegen.ipynb", "06_hysteresis_models.ipynb",
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name}: a code cell has stored outputs"
            assert cell.execution_count is None, f"{path.name}: a code cell has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, executed_notebooks):
    run = executed_notebooks[1][path.name]
    assert run.error is None, run.error
    assert run.left_files == [], f"the notebook wrote files into its working directory: {run.left_files}"
    nb = nbformat.read(run.executed, as_version=4)
    assert all(cell.execution_count is not None for cell in nb.cells if cell.cell_type == "code")


def test_a_failing_notebook_is_reported(tmp_path):
    from tools.notebook_runner import execute

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("open('left.txt', 'w').close()"),
                                         nbformat.v4.new_code_cell("1 / 0")])
    nbformat.write(nb, tmp_path / "bad.ipynb")
    run = execute(tmp_path / "bad.ipynb", tmp_path / "out")
    assert "ZeroDivisionError" in run.error and run.left_files == ["left.txt"] and not run.ok
    assert (tmp_path / "out" / "bad.ipynb").is_file()


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_asserts_its_claims(path):
    """Notebooks 01-06 printed their numbers and asserted nothing (#23: 05 printed ``ok = False`` and passed).
    Each now checks what it prints and states (assertions in its code cells, run by test_notebook_executes)."""
    nb = nbformat.read(path, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    n = sum(code.count(s) for s in ("assert ", "assert_allclose(", "assert_array_equal(", "raise AssertionError"))
    assert n >= 5, f"{path.name}: {n} checks"


def test_a_notebook_assertion_fires_on_a_wrong_input(tmp_path):
    """The checks can fail: notebook 02 run with the other reading of k ([1, 10] instead of the paper's [10, 1]),
    injected into its ``parameters`` cell (papermill's convention, tools/notebook_runner.inject_parameters), stops
    at the first claim about the paper's poles and P."""
    from tools.notebook_runner import execute

    path = ROOT / "notebooks" / "02_design_checks.ipynb"
    run = execute(path, tmp_path / "out", parameters={"k": [1.0, 10.0]})
    assert not run.ok and "AssertionError" in run.error
    nb = nbformat.read(run.executed, as_version=4)
    assert any("injected-parameters" in c.metadata.get("tags", []) for c in nb.cells)


def test_parameters_are_injected_only_where_declared(tmp_path):
    from tools.notebook_runner import inject_parameters

    nb = nbformat.read(ROOT / "notebooks" / "02_design_checks.ipynb", as_version=4)
    with pytest.raises(ValueError, match="'kk' is not a parameter"):
        inject_parameters(nb, {"kk": [1.0, 10.0]})
    inject_parameters(nb, {"k": [1.0, 10.0], "Q": 2.0})
    i = next(i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
    assert nb.cells[i + 1].source == "k = [1.0, 10.0]\nQ = 2.0"
    bare = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1")])
    with pytest.raises(ValueError, match="no cell tagged 'parameters'"):
        inject_parameters(bare, {"x": 2})


def test_the_cache_reuses_a_run_only_for_the_same_notebook_and_package(tmp_path, monkeypatch):
    # issue #28: repeated builds reuse executed notebooks; a changed notebook or package source is a miss
    from tools import notebook_runner
    from tools.notebook_runner import execute_all

    package = tmp_path / "pkg"
    package.mkdir()
    (package / "mod.py").write_text("VALUE = 1\n", encoding="utf-8")
    monkeypatch.setattr(notebook_runner, "PACKAGE", package)
    cache, src = tmp_path / "cache", tmp_path / "nb.ipynb"

    def run(code: str, out: str) -> tuple[bool, str]:
        # a fixed cell id: nbformat gives a new cell a random one, which would change the file
        nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(code, id="cell")]), src)
        r = execute_all(tmp_path / out, [src], cache=cache)["nb.ipynb"]
        assert r.ok, r.error
        return r.cached, nbformat.read(r.executed, as_version=4).cells[0].outputs[0]["text"]

    assert run("print(6 * 7)", "a") == (False, "42\n")
    assert run("print(6 * 7)", "b") == (True, "42\n")  # the same notebook and package: the stored copy
    assert run("print(6 * 8)", "c") == (False, "48\n")  # the notebook changed
    (package / "mod.py").write_text("VALUE = 2\n", encoding="utf-8")
    assert run("print(6 * 8)", "d") == (False, "48\n")  # a package source changed
    (package / "new.py").write_text("", encoding="utf-8")
    assert run("print(6 * 8)", "e") == (False, "48\n")  # a package source was added
    assert run("print(6 * 8)", "f") == (True, "48\n")
    # a failing run is not stored: it runs again (and fails again) next time
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1 / 0")]), src)
    for out in ("g", "h"):
        r = execute_all(tmp_path / out, [src], cache=cache)["nb.ipynb"]
        assert not r.ok and not r.cached and "ZeroDivisionError" in r.error


def test_the_cache_key_covers_the_environment(tmp_path, monkeypatch):
    from tools.notebook_runner import cache_folder, cache_key

    nb = tmp_path / "nb.ipynb"
    nb.write_text("{}", encoding="utf-8")
    assert cache_key(nb, b"numpy==2.0") != cache_key(nb, b"numpy==2.1")
    assert cache_key(nb, b"numpy==2.0") == cache_key(nb, b"numpy==2.0")
    monkeypatch.setenv("HYSFUZZ_NOTEBOOK_CACHE", "off")
    assert cache_folder() is None
    monkeypatch.setenv("HYSFUZZ_NOTEBOOK_CACHE", str(tmp_path))
    assert cache_folder() == tmp_path
