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
