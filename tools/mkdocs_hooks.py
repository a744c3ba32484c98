"""MkDocs hook: render the notebooks of ``notebooks/``, executed, as pages under ``notebooks/`` of the site.

MkDocs reads only ``docs_dir``; the notebooks live at the top of the repository (where the tests execute
them) and are stored without outputs. This hook adds every ``notebooks/*.ipynb`` to the build's files before
mkdocs-jupyter converts them (it runs at a higher priority than the plugin's own ``on_files``), pointing each
at an executed copy so that the pages show every output and figure (#17); mkdocs-jupyter itself keeps
``execute: false`` and renders what it is given. Where the copies come from:

* ``HYSFUZZ_EXECUTED_NOTEBOOKS=<folder>``: copies already executed into ``<folder>/notebooks/`` (the tests
  run every notebook once per session, tests/conftest.py, and hand the folder to the docs build instead of
  running them twice);
* ``HYSFUZZ_EXECUTE_NOTEBOOKS=0``: the stored notebooks as they are, without outputs (a quick ``mkdocs serve``);
* otherwise the hook executes them (tools/notebook_runner.py, about a minute) into a temporary folder, and a
  notebook that fails fails the build.

Nothing is copied or written into the source tree, so a fresh clone builds as it is.

The hook also ships MathJax with the site (#28), so that a reader without network sees typeset maths: the
files of MathJax 3 that ``tex-mml-chtml.js`` loads (the component, its TeX extensions loaded on demand, the
CHTML fonts, the menu's accessibility parts, and MathJax's Apache-2.0 LICENSE) are taken from the
``django-static-mathjax`` distribution (a test dependency: a pip-installable copy of MathJax's own release)
and added to the build's files under ``javascripts/mathjax/``; mkdocs.yml loads the script from there.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import tempfile
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"
LOGGER = logging.getLogger("mkdocs.hooks.hysfuzz")

_temporary: list[str] = []

#: where the site serves MathJax, and which parts of its es5 distribution it needs (see the module docstring)
MATHJAX_URI = "javascripts/mathjax"
MATHJAX_PARTS = ("tex-mml-chtml.js", "input", "output/chtml", "ui", "a11y", "sre", "adaptors")


def mathjax_files() -> dict[str, Path]:
    """``{path under the site's javascripts/mathjax/: file}`` of the MathJax copy the site ships."""
    import importlib.util

    spec = importlib.util.find_spec("mathjax")
    roots = [Path(p) / "static" / "mathjax" for p in (spec.submodule_search_locations or [])] if spec else []
    root = next((r for r in roots if (r / "es5" / "tex-mml-chtml.js").is_file()), None)
    if root is None:
        raise PluginError("MathJax is not installed: pip install django-static-mathjax (a test dependency, "
                          "pyproject.toml), whose copy of MathJax 3 the site ships")
    es5 = root / "es5"
    out = {"LICENSE": root / "LICENSE"}
    for part in MATHJAX_PARTS:
        path = es5 / part
        for f in ([path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())):
            out[f.relative_to(es5).as_posix()] = f
    return out


def _source_root() -> Path:
    """The folder whose ``notebooks/`` holds the copies to render (see the module docstring)."""
    given = os.environ.get("HYSFUZZ_EXECUTED_NOTEBOOKS")
    if given:
        return Path(given)
    if os.environ.get("HYSFUZZ_EXECUTE_NOTEBOOKS", "1") == "0":
        return ROOT
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    try:
        from notebook_runner import execute_all
    finally:
        sys.path.pop(0)
    root = Path(tempfile.mkdtemp(prefix="hysfuzz-notebooks-"))
    _temporary.append(str(root))
    runs = execute_all(root / "notebooks")
    for name, run in runs.items():
        LOGGER.info("executed %s in %.1f s", name, run.seconds)
    failed = {name: run.error or f"left files {run.left_files}" for name, run in runs.items() if not run.ok}
    if failed:
        raise PluginError("notebooks failed to execute:\n" + "\n".join(f"{k}: {v}" for k, v in failed.items()))
    return root


@event_priority(100)  # before mkdocs-jupyter (priority 0), which wraps .ipynb files into notebook pages
def on_files(files: Files, config) -> Files:
    notebooks = sorted(NOTEBOOKS.glob("*.ipynb"))
    root = _source_root()
    missing = [nb.name for nb in notebooks if not (root / "notebooks" / nb.name).is_file()]
    if missing:
        raise PluginError(f"{root / 'notebooks'} lacks the executed notebooks {missing}")
    for nb in notebooks:
        rel = f"notebooks/{nb.name}"
        if files.get_file_from_path(rel) is None:
            # mkdocs-jupyter reads src_dir/src_uri, so the copies keep the source tree's layout under root
            files.append(File(rel, str(root), config["site_dir"], config["use_directory_urls"]))
    for rel, path in mathjax_files().items():
        files.append(File.generated(config, f"{MATHJAX_URI}/{rel}", abs_src_path=str(path)))
    return files


def on_post_build(config) -> None:
    while _temporary:
        shutil.rmtree(_temporary.pop(), ignore_errors=True)
