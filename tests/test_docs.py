"""The documentation builds strictly (issue #6): ``mkdocs build --strict`` turns every warning into an error.

Warnings include a broken link or cross-reference (``[hysfuzz.simulate][]`` to a function that was renamed),
a page missing from the nav, and docstring sections that mkdocstrings cannot parse. The site goes to a
temporary directory; nothing is written into the repository.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")
pytest.importorskip("mkdocs_jupyter")

ROOT = Path(__file__).resolve().parent.parent


def test_docs_build_strict(tmp_path):
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # the pages the issue asks for, the notebooks and the API reference are all there
    for page in ("index.html", "getting-started/index.html", "theory/index.html", "differences/index.html",
                 "api/index.html", "notebooks/01_hysteresis/index.html", "notebooks/02_design_checks/index.html",
                 "notebooks/03_iafc_example1/index.html", "notebooks/04_comparison/index.html",
                 "notebooks/05_codegen/index.html", "notebooks/06_hysteresis_models/index.html",
                 "guide/cli/index.html", "results/index.html", "codegen/index.html"):
        assert (site / page).is_file(), f"{page} missing from the built site"
    api = (site / "api" / "index.html").read_text(encoding="utf-8")
    for name in ("hysfuzz.simulation.run.simulate", "hysfuzz.controllers.iafc.IAFC",
                 "hysfuzz.hysteresis.backlash.BacklashLike", "hysfuzz.controllers.backstepping.AdaptiveBackstepping",
                 "hysfuzz.reproduction.runs.reproduce", "hysfuzz.codegen.export", "hysfuzz.sweeps.core.sweep"):
        assert f'id="{name}"' in api, f"{name} missing from the API reference"


# ------------------------------------------------------------------------------------------------------------
# The Python examples of the README and of the pages run as printed (each file's blocks in order, in one
# fresh interpreter, in a temporary directory), so the documentation cannot drift from the code.
# blocks fenced ```python are executed; ```py marks an illustration too large to run here (a cluster sweep)
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAGES_WITH_CODE = [p for p in PAGES if FENCE.search(p.read_text(encoding="utf-8"))]


def _blocks(path: Path) -> str:
    return "\n\n".join(FENCE.findall(path.read_text(encoding="utf-8")))


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


# one interpreter for all the pages (the imports dominate), each page in a fresh namespace and directory
_RUNNER = """
import os, sys, traceback
failures = {}
for i, (name, code) in enumerate(PAGES):
    os.makedirs(str(i), exist_ok=True)
    os.chdir(str(i))
    try:
        exec(compile(code, name, "exec"), {"__name__": "__main__"})
    except BaseException:
        failures[name] = traceback.format_exc()
    os.chdir("..")
for name, tb in failures.items():
    print("=== " + name + " ===", tb, sep="\\n", file=sys.stderr)
sys.exit(1 if failures else 0)
"""


def test_pages_with_code_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in PAGES_WITH_CODE}
    assert {"README.md", "docs/getting-started.md", "docs/guide/simulation.md"} <= names


def test_python_examples_of_the_pages_run(tmp_path):
    pages = [(p.relative_to(ROOT).as_posix(), _blocks(p)) for p in PAGES_WITH_CODE if p.name != "README.md"]
    proc = _python(f"PAGES = {pages!r}\n" + _RUNNER, tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_readme_example_runs_and_matches_its_text(tmp_path):
    # the README says: "It prints an MSE of about 5.7e-4 ... and writes example1.png"
    proc = _python(_blocks(ROOT / "README.md"), tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    mse, mse_after = (float(v) for v in proc.stdout.split()[:2])
    assert 5.5e-4 < mse < 5.9e-4
    assert mse_after < mse / 10
    assert (tmp_path / "example1.png").stat().st_size > 1000


# ------------------------------------------------------------------------------------------------------------
# The lists of notebooks and verbs in the README and on the pages stay complete.
NOTEBOOK_FILES = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("page", ["README.md", "docs/index.md", "docs/getting-started.md", "mkdocs.yml"])
def test_every_notebook_is_listed(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    missing = [nb for nb in NOTEBOOK_FILES if nb not in text]
    assert not missing, f"{page} does not list {missing}"


def _verbs() -> list[str]:
    import click

    from hysfuzz.cli import main

    out = []
    for name, cmd in main.commands.items():
        if isinstance(cmd, click.Group):
            out += [f"{name} {sub}" for sub in cmd.commands]
        else:
            out.append(name)
    return sorted(out)


def test_every_verb_is_documented():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    cli_page = (ROOT / "docs" / "guide" / "cli.md").read_text(encoding="utf-8")
    verbs = _verbs()
    assert {"design", "run", "reproduce", "codegen", "sweep", "study hysteresis"} <= set(verbs)
    for verb in verbs:
        assert f"`hysfuzz {verb}" in readme, f"the README's CLI table lacks hysfuzz {verb}"
        assert f"## `hysfuzz {verb}`" in cli_page, f"docs/guide/cli.md has no section for hysfuzz {verb}"
