"""Shared fixtures: the notebooks, executed once per test session for both their tests and the docs build (#17)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def executed_notebooks(tmp_path_factory) -> tuple[Path, dict]:
    """``(root, runs)``: every notebook executed once into ``root/notebooks/`` (tools/notebook_runner.py).

    tests/test_notebooks.py checks each run; tests/test_docs.py builds the site from these copies
    (``HYSFUZZ_EXECUTED_NOTEBOOKS=root``) instead of executing them a second time.
    """
    pytest.importorskip("nbformat")
    pytest.importorskip("nbclient")
    from tools.notebook_runner import cache_folder, execute_all

    root = tmp_path_factory.mktemp("executed")
    # a copy executed for the same notebook, package and environment is reused (tools/notebook_runner.py's
    # cache, .cache/notebooks/ by default: a fresh clone, as in CI, executes every notebook)
    return root, execute_all(root / "notebooks", cache=cache_folder())


@pytest.fixture(scope="session")
def compiler() -> str:
    """The host C compiler the code-generation tests build with; the test is skipped (saying so) without one."""
    from hysfuzz import codegen

    cc = codegen.find_compiler()
    if cc is None:
        pytest.skip("no C compiler found (gcc/cc/$CC)")
    return cc


_SHARED_GROUPS = {"test_notebooks": "notebooks", "test_docs": "notebooks"}


def pytest_configure(config):
    """``HYSFUZZ_REQUIRE_PIL=1`` (set by .ci/run where it installed the ARM toolchain and QEMU): the
    processor-in-the-loop tests must run, so a toolchain hysfuzz does not find is an error, not a skip."""
    import os

    if os.environ.get("HYSFUZZ_REQUIRE_PIL"):
        from hysfuzz.codegen import pil

        missing = pil.pil_missing()
        if missing is not None:
            raise pytest.UsageError(f"HYSFUZZ_REQUIRE_PIL is set but processor-in-the-loop cannot run: {missing}")


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``-n auto --dist loadgroup``, the README's command), one worker runs each test file, so a
    module-scoped fixture (a compiled export, a reproduced folder) is built once; the notebook tests and the docs
    build share one worker, because both read the notebooks that the session fixture executes once."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else item.nodeid
        item.add_marker(pytest.mark.xdist_group(_SHARED_GROUPS.get(module, module)))
