"""Execute every notebook in ``notebooks/`` (issue #6): a notebook that no longer runs is a failing test.

The notebooks are stored without outputs; each is executed top to bottom by nbclient in a fresh
``python3`` kernel (ipykernel), in a temporary working directory so that nothing is written into the
repository, with this source tree first on the kernel's path. New notebooks are picked up by the glob.
"""

from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

#: seconds allowed for one cell, and for a whole notebook
CELL_TIMEOUT = 300
NOTEBOOK_TIMEOUT = 600


@contextmanager
def _time_limit(seconds: int, what: str):
    """Fail with TimeoutError when the block runs longer than ``seconds`` (POSIX main thread only)."""
    if not hasattr(signal, "SIGALRM") or threading.current_thread() is not threading.main_thread():
        yield
        return

    def _alarm(signum, frame):
        raise TimeoutError(f"{what} took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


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
def test_notebook_executes(path, tmp_path, monkeypatch):
    path_env = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    monkeypatch.setenv("PYTHONPATH", path_env)
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    with _time_limit(NOTEBOOK_TIMEOUT, path.name):
        client.execute()
    errors = [
        out for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs if out.output_type == "error"
    ]
    assert not errors
    assert list(tmp_path.iterdir()) == [], "the notebook wrote files into its working directory"
