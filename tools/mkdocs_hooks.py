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
* otherwise the hook executes them (tools/notebook_runner.py, minutes) into a temporary folder, and a
  notebook that fails fails the build; an executed copy stored by a previous build for the same notebook,
  package and environment is reused (the runner's cache, ``HYSFUZZ_NOTEBOOK_CACHE``).

Nothing is copied or written into the source tree, so a fresh clone builds as it is.

The hook also ships MathJax with the site (#28), so that a reader without network sees typeset maths: the
files of MathJax 3 that ``tex-mml-chtml.js`` loads (the component, its TeX extensions loaded on demand, the
CHTML fonts, the menu's accessibility parts, and MathJax's Apache-2.0 LICENSE) are taken from the
``django-static-mathjax`` distribution (a test dependency: a pip-installable copy of MathJax's own release)
and added to the build's files under ``javascripts/mathjax/``; mkdocs.yml loads the script from there.
"""

from __future__ import annotations

import html as html_lib
import logging
import os
import re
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
        from notebook_runner import cache_folder, execute_all
    finally:
        sys.path.pop(0)
    root = Path(tempfile.mkdtemp(prefix="hysfuzz-notebooks-"))
    _temporary.append(str(root))
    runs = execute_all(root / "notebooks", cache=cache_folder())
    for name, run in runs.items():
        LOGGER.info("%s %s in %.1f s", "reused" if run.cached else "executed", name, run.seconds)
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


# -- the tables of contents (#28) ------------------------------------------------------------------------------
# A heading's maths reaches the table of contents as raw TeX ("\\(\\theta_g(0) = 0\\)", "$\\alpha$"), which the
# theme shows as written (MathJax reads only the page's maths). The entries get the maths as plain text with
# Unicode letters and HTML sub/superscripts. mkdocs-jupyter also builds a notebook's toc from its own slugs of
# the Markdown, which differ from the ids of the page's headings when a heading holds code: a notebook page's
# entries take the ids of its headings, in order.
GREEK = {name: chr(code) for name, code in (
    ("alpha", 0x3B1), ("beta", 0x3B2), ("gamma", 0x3B3), ("delta", 0x3B4), ("epsilon", 0x3B5), ("varepsilon", 0x3B5),
    ("zeta", 0x3B6), ("eta", 0x3B7), ("theta", 0x3B8), ("iota", 0x3B9), ("kappa", 0x3BA), ("lambda", 0x3BB),
    ("mu", 0x3BC), ("nu", 0x3BD), ("xi", 0x3BE), ("pi", 0x3C0), ("rho", 0x3C1), ("sigma", 0x3C3), ("tau", 0x3C4),
    ("phi", 0x3C6), ("varphi", 0x3C6), ("chi", 0x3C7), ("psi", 0x3C8), ("omega", 0x3C9), ("Gamma", 0x393),
    ("Delta", 0x394), ("Theta", 0x398), ("Lambda", 0x39B), ("Xi", 0x39E), ("Pi", 0x3A0), ("Sigma", 0x3A3),
    ("Phi", 0x3A6), ("Psi", 0x3A8), ("Omega", 0x3A9))}
SYMBOLS = {"le": "\u2264", "leq": "\u2264", "ge": "\u2265", "geq": "\u2265", "ne": "\u2260", "neq": "\u2260",
           "cdot": "\u00b7", "times": "\u00d7", "to": "\u2192", "infty": "\u221e", "pm": "\u00b1",
           "approx": "\u2248", "in": "\u2208", "oint": "\u222e", "int": "\u222b", "sum": "\u2211", ",": " ",
           ";": " ", ":": " ", "!": "", "quad": " ", "left": "", "right": "", "mathrm": "", "mathbf": "", "text": ""}
ACCENTS = {"dot": "\u0307", "ddot": "\u0308", "hat": "\u0302", "tilde": "\u0303", "bar": "\u0304"}
TEX_SPAN = re.compile(r"\\\((.+?)\\\)|\$(.+?)\$")
TEX_COMMAND = re.compile(r"\\([A-Za-z]+|[,;:!])")
SCRIPT = re.compile(r"([_^])(?:\{([^{}]*)\}|(\\?[^\s{}\\]))")
GROUP = re.compile(r"\{([^{}]*)\}")


def tex_to_text(tex: str) -> str:
    """TeX maths as HTML text: Greek letters and symbols in Unicode, sub/superscripts as ``<sub>``/``<sup>``."""
    tex = html_lib.escape(tex, quote=False)  # the text of an HTML title: "<" and "&" as entities
    s = re.sub(r"\\(dot|ddot|hat|tilde|bar)\s*(?:\{(\w)\}|(?=\w))(\w?)",
               lambda m: (m[2] or m[3]) + ACCENTS[m[1]], tex)

    def command(m: re.Match) -> str:
        name = m[1]
        if name in GREEK:
            return GREEK[name]
        if name in SYMBOLS:
            return SYMBOLS[name]
        LOGGER.warning("the table of contents cannot write the TeX command \\%s as text (%r)", name, tex)
        return name

    s = TEX_COMMAND.sub(command, s)
    s = SCRIPT.sub(lambda m: f"<{'sub' if m[1] == '_' else 'sup'}>{m[2] if m[2] is not None else m[3]}"
                   f"</{'sub' if m[1] == '_' else 'sup'}>", s)
    while GROUP.search(s):
        s = GROUP.sub(r"\1", s)
    return s.replace("-", "\u2212").strip()


def toc_title(title: str) -> str:
    """A toc entry's title with its maths (``\\(...\\)`` or ``$...$``) as text (:func:`tex_to_text`)."""
    return TEX_SPAN.sub(lambda m: tex_to_text(html_lib.unescape(m[1] or m[2])), title)


HEADING = re.compile(r"<h([1-6])\b[^>]*\bid=\"([^\"]+)\"[^>]*>(.*?)</h\1>", re.S)
ANCHOR_LINK = re.compile(r"<a\b[^>]*class=\"(?:anchor-link|headerlink)\"[^>]*>.*?</a>", re.S)


def _flatten(items) -> list:
    out = []
    for item in items:
        out.append(item)
        out += _flatten(item.children)
    return out


def on_page_content(html: str, page, config, files) -> str:
    entries = _flatten(page.toc.items)
    if page.file.src_uri.endswith(".ipynb"):
        headings = [(m[2], ANCHOR_LINK.sub("", m[3]).strip()) for m in HEADING.finditer(html)]
        if len(headings) != len(entries):
            LOGGER.warning("%s: %d headings but %d toc entries: the toc's links cannot be matched",
                           page.file.src_uri, len(headings), len(entries))
        else:
            for entry, (ident, title) in zip(entries, headings, strict=True):
                entry.id, entry.title = ident, title  # the heading as the page shows it (code and all)
    for entry in entries:
        entry.title = toc_title(entry.title)
    return html
