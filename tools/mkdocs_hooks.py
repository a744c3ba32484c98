"""MkDocs hook: render the notebooks of ``notebooks/`` as pages under ``notebooks/`` of the site.

MkDocs reads only ``docs_dir``; the notebooks live at the top of the repository (where the tests execute
them), so this hook adds every ``notebooks/*.ipynb`` to the build's files before mkdocs-jupyter converts
them (it runs at a higher priority than the plugin's own ``on_files``). Nothing is copied or written into
the source tree, so a fresh clone builds as it is.
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"


@event_priority(100)  # before mkdocs-jupyter (priority 0), which wraps .ipynb files into notebook pages
def on_files(files: Files, config) -> Files:
    for nb in sorted(NOTEBOOKS.glob("*.ipynb")):
        rel = f"notebooks/{nb.name}"
        if files.get_file_from_path(rel) is None:
            files.append(File(rel, str(ROOT), config["site_dir"], config["use_directory_urls"]))
    return files
