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


@pytest.fixture(scope="module")
def site(tmp_path_factory, executed_notebooks) -> Path:
    """The site, built once for the tests of this module by ``mkdocs build --strict``.

    The notebook pages render the copies the session already executed (tests/conftest.py): the notebooks
    run once in the test run, not once for their tests and again for the docs.
    """
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", HYSFUZZ_EXECUTED_NOTEBOOKS=str(executed_notebooks[0]))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    site = tmp_path_factory.mktemp("docs") / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return site


def test_docs_build_strict(site):
    # the pages the issue asks for, the notebooks and the API reference are all there
    for page in ("index.html", "getting-started/index.html", "theory/index.html", "differences/index.html",
                 "api/index.html", "notebooks/01_hysteresis/index.html", "notebooks/02_design_checks/index.html",
                 "notebooks/03_iafc_example1/index.html", "notebooks/04_comparison/index.html",
                 "notebooks/05_codegen/index.html", "notebooks/06_hysteresis_models/index.html",
                 "guide/cli/index.html", "results/index.html", "codegen/index.html"):
        assert (site / page).is_file(), f"{page} missing from the built site"
    api = _api_pages(site)
    for name in ("hysfuzz.simulation.run.simulate", "hysfuzz.controllers.iafc.IAFC",
                 "hysfuzz.hysteresis.backlash.BacklashLike", "hysfuzz.controllers.backstepping.AdaptiveBackstepping",
                 "hysfuzz.reproduction.runs.reproduce", "hysfuzz.codegen.export", "hysfuzz.sweeps.core.sweep"):
        assert f'id="{name}"' in api, f"{name} missing from the API reference"


def _api_pages(site: Path) -> str:
    """The HTML of every page of the API reference (docs/api.md and docs/api/*.md), concatenated."""
    return "".join(p.read_text(encoding="utf-8") for p in sorted((site / "api").rglob("index.html")))


IMAGE = re.compile(r'<img\b[^>]*\bsrc="data:image/png;base64,')


@pytest.mark.parametrize("notebook", sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb")))
def test_notebook_page_shows_its_outputs_and_figures(site, executed_notebooks, notebook):
    import nbformat

    nb = nbformat.read(executed_notebooks[0] / "notebooks" / f"{notebook}.ipynb", as_version=4)
    figures = sum("image/png" in out.get("data", {}) for cell in nb.cells if cell.cell_type == "code"
                  for out in cell.outputs)
    assert figures >= 1, f"{notebook} makes no figure"
    page = (site / "notebooks" / notebook / "index.html").read_text(encoding="utf-8")
    assert len(IMAGE.findall(page)) == figures, f"the page of {notebook} does not show its {figures} figures"


def test_notebook_maths_is_typeset(site):
    # mkdocs-jupyter leaves a Markdown cell's $...$ as written (its own MathJax 2 loader is empty): the site's
    # MathJax configuration must read those cells too, with $ delimiters, besides pymdownx.arithmatex's spans
    config = (ROOT / "docs" / "javascripts" / "mathjax.js").read_text(encoding="utf-8")
    process = re.search(r'processHtmlClass: "([^"]+)"', config)[1].split("|")
    assert {"arithmatex", "jp-MarkdownOutput"} <= set(process)
    assert '["$", "$"]' in config and '["$$", "$$"]' in config
    page = (site / "notebooks" / "03_iafc_example1" / "index.html").read_text(encoding="utf-8")
    assert re.search(r'class="[^"]*\bjp-MarkdownOutput\b[^"]*"[^>]*>\s*<h1[^$]*\$\$\\dot x_1', page)


# ------------------------------------------------------------------------------------------------------------
# The docstrings are numpydoc written with reST roles (issue #17); tools/griffe_rst.py turns them into Markdown
# maths and autorefs cross-references at build time. The built pages show none of the raw markup, and no
# cross-reference is left unresolved (a broken one also fails --strict, through mkdocs-autorefs' warning).
RAW_REST = re.compile(r":(?:py:)?(?:math|func|meth|attr|class|mod|data|obj|exc|const):(?=`|<code>)|\.\. math::")
UNRESOLVED_REF = re.compile(r"\[[^\]\n]+\]\[[A-Za-z_][\w.]*\]")
NOT_TEXT = re.compile(r"<(style|script)\b.*?</\1>", re.S)  # CSS selectors look like [a][b]
ATTRIBUTES = re.compile(r"<(/?\w+)\b[^>]*>")  # an admonition's class holds its title's Markdown, not shown
CODE = re.compile(r"<(pre|code)>.*?</\1>", re.S)


def raw_markup(html: str) -> list[str]:
    """The raw reST roles and directives, and the unresolved ``[title][identifier]`` references, of a page."""
    html = ATTRIBUTES.sub(r"<\1>", NOT_TEXT.sub("", html))
    # a role renders as ":math:<code>x</code>"; code blocks are skipped for references (they may hold a[i][j])
    return [m[0] for m in RAW_REST.finditer(html)] + [m[0] for m in UNRESOLVED_REF.finditer(CODE.sub("", html))]


def test_raw_markup_is_detected():
    assert raw_markup("<p>with :math:<code>c &gt; B</code> and :func:<code>simulate</code></p>") == [
        ":math:", ":func:"]
    assert raw_markup("<p>.. math:: x = 1, :py:meth:`f`</p>") == [".. math::", ":py:meth:"]
    left = "[simulate][hysfuzz.simulation.run.simulate]"
    assert raw_markup(f"<p>see {left}</p>") == [left]
    assert raw_markup('<p><a href="#x"><code>simulate</code></a>, <span class="arithmatex">\\(x\\)</span>, '
                      "the ratio 3:2</p><pre><code>a[i][j]</code></pre><style>a[x][y] {}</style>"
                      '<details class="see-[`x`][y]"><summary>see <a href="#y">x</a></summary></details>') == []


def pages_where(site: Path, check, skip: str | None = None) -> dict[str, list[str]]:
    """``{page: what check found}`` for every built page of ``site`` where ``check(html)`` finds something (pages
    under the top folder ``skip`` left out)."""
    found = {}
    for page in sorted(site.rglob("*.html")):
        rel = page.relative_to(site)
        if skip is not None and rel.parts[0] == skip:
            continue
        bad = check(page.read_text(encoding="utf-8"))
        if bad:
            found[rel.as_posix()] = bad
    return found


def test_no_raw_rest_markup_or_unresolved_reference_in_the_site(site):
    found = pages_where(site, lambda html: sorted(set(raw_markup(html)))[:5])
    assert not found, f"raw reST markup or unresolved references in the built site: {found}"


def test_api_reference_typesets_maths_and_links_names(site):
    api = _api_pages(site)
    assert "mathjax" in api.lower(), "the API page does not load MathJax"
    # (2) of the paper, the backlash-like model, as a display block; a :math: role as an inline span
    assert '<div class="arithmatex">\\[\n\\dot\\omega = \\alpha\\,|\\dot u|' in api
    assert '<span class="arithmatex">\\(c &gt; B &gt; 0\\)</span>' in api
    # :func:`rk4_in_u` in hysfuzz.hysteresis.base links to the function's heading
    assert 'href="#hysfuzz.hysteresis.base.rk4_in_u"><code>rk4_in_u</code></a>' in api
    # a name documented on another API page links there (one page per package, issue #28)
    simulation = (site / "api" / "simulation" / "index.html").read_text(encoding="utf-8")
    assert 'href="../scenario/#hysfuzz.scenario.Scenario"' in simulation
    # a name outside the package stays code: numpy has no page here (no network for its inventory)
    assert "<code>numpy.poly</code>" in api and 'href="#numpy.poly"' not in api


def test_griffe_extension_converts_and_flags_unknown_names():
    import griffe

    sys.path.insert(0, str(ROOT / "tools"))
    try:
        from griffe_rst import ReSTRoles, convert_math
    finally:
        sys.path.remove(str(ROOT / "tools"))
    assert convert_math("Model:\n\n.. math:: a = b\n          + c\n\nwith d.") == \
        "Model:\n\n$$\na = b\n+ c\n$$\n\nwith d."
    ext = ReSTRoles()
    pkg = griffe.load("hysfuzz.errors", search_paths=[str(ROOT)], extensions=griffe.load_extensions(ext))
    owner = pkg["HysfuzzError"]
    assert ext.convert(":math:`x_1` and :class:`ParameterError`", owner) == \
        "$x_1$ and [`ParameterError`][hysfuzz.errors.ParameterError]"
    assert ext.convert(":func:`os.replace`", owner) == "`os.replace`"
    assert ext.unresolved == []
    assert ext.convert(":func:`no_such_function`", owner) == "`no_such_function`"
    assert ext.unresolved == [("hysfuzz.errors.HysfuzzError", ":func:`no_such_function`")]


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


# ------------------------------------------------------------------------------------------------------------
# Every default the API reference shows is the signature's (issue #28): griffe's numpy parser gives every name
# of a combined entry ("rtol, atol : float") the first name's default, so such an entry showed atol = 1e-08
# where the code has 1e-10. The parameter tables of the BUILT pages are read back and compared with
# inspect.signature of the object each heading documents.
def _object(path: str):
    """The object a heading id such as ``hysfuzz.simulation.run.simulate`` names (None if it does not import)."""
    import importlib

    parts = path.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        try:
            for part in parts[k:]:
                obj = getattr(obj, part)
        except AttributeError:
            return None, None
        module = importlib.import_module(".".join(parts[:k]))
        return obj, module
    return None, None


def shown_defaults(html: str) -> dict[str, dict[str, str | None]]:
    """``{heading id: {parameter: shown default, None for "required"}}`` of a page's Parameters tables."""
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(html, "html.parser")
    out: dict[str, dict[str, str | None]] = {}
    for heading in soup.select(".doc-heading[id]"):
        body = heading.find_next_sibling(class_="doc-contents")
        if body is None:
            continue
        for title in body.find_all(class_="doc-section-title", recursive=True):
            if title.get_text(strip=True) != "Parameters:" or title.find_parent(class_="doc-contents") is not body:
                continue
            table = title.find_next("table")
            head = [th.get_text(strip=True) for th in table.select("thead th")]
            if "Default" not in head:
                continue
            rows = out.setdefault(heading["id"], {})
            for tr in table.select("tbody > tr"):
                cells = tr.find_all("td", recursive=False)
                name = cells[head.index("Name")].get_text(strip=True)
                cell = cells[head.index("Default")]
                rows[name] = None if cell.find("em") and cell.get_text(strip=True) == "required" \
                    else cell.get_text(strip=True)
    return out


def wrong_defaults(html: str) -> list[str]:
    """The parameters whose shown default differs from ``inspect.signature`` of the documented object."""
    import inspect

    import numpy as np

    bad = []
    for ident, rows in shown_defaults(html).items():
        obj, module = _object(ident)
        if obj is None:
            continue
        try:
            params = inspect.signature(obj).parameters
        except (TypeError, ValueError):
            continue
        for name, shown in rows.items():
            p = params.get(name.lstrip("*"))
            if p is None or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            if shown is None or p.default is inspect.Parameter.empty:
                if (shown is None) != (p.default is inspect.Parameter.empty):
                    bad.append(f"{ident}({name}): shows {shown or 'required'}, signature {p.default}")
                continue
            try:
                value = eval(shown, dict(vars(module)))  # the source expression griffe shows, in its module
            except Exception:  # noqa: BLE001 - an expression the module cannot evaluate is reported as wrong
                bad.append(f"{ident}({name}): shows {shown!r}, which does not evaluate")
                continue
            same = value is p.default or (type(value) is type(p.default) and bool(np.all(value == p.default)))
            if not same:
                bad.append(f"{ident}({name}): shows {shown}, signature {p.default!r}")
    return bad


def test_wrong_default_is_detected():
    row = ('<tr><td><code>{name}</code></td><td><code>float</code></td><td>x</td><td>{default}</td></tr>')
    page = ('<h3 class="doc doc-heading" id="hysfuzz.simulation.run.simulate">simulate</h3>'
            '<div class="doc doc-contents"><p><span class="doc-section-title">Parameters:</span></p>'
            "<table><thead><tr><th>Name</th><th>Type</th><th>Description</th><th>Default</th></tr></thead><tbody>"
            + row.format(name="scenario", default="<em>required</em>")
            + row.format(name="rtol", default="<code>1e-08</code>")
            + row.format(name="atol", default="<code>{atol}</code>")
            + row.format(name="mode", default="<code>&#34;continuous&#34;</code>")
            + "</tbody></table></div>")
    assert wrong_defaults(page.format(atol="1e-10")) == []
    assert wrong_defaults(page.format(atol="1e-08")) == [
        "hysfuzz.simulation.run.simulate(atol): shows 1e-08, signature 1e-10"]
    required = page.format(atol="1e-10").replace("<code>1e-08</code>", "<em>required</em>")
    assert wrong_defaults(required) == ["hysfuzz.simulation.run.simulate(rtol): shows required, signature 1e-08"]


def test_every_default_the_api_reference_shows_is_the_signatures(site):
    found, checked = [], 0
    for page in sorted(site.rglob("*.html")):
        html = page.read_text(encoding="utf-8")
        if "doc-heading" in html:
            checked += sum(len(rows) for rows in shown_defaults(html).values())
            found += wrong_defaults(html)
    assert checked > 300, f"only {checked} parameters found in the API reference: the parser no longer reads it"
    assert not found, "defaults that differ from the signature:\n" + "\n".join(found)


# ------------------------------------------------------------------------------------------------------------
# One API page per package or top-level module (issue #28, python-control's layout): docs/api/<name>.md, each
# in the nav and in the index docs/api.md, with a summary table of its public names (mkdocstrings' summary).
def _api_modules() -> list[str]:
    import pkgutil

    import hysfuzz

    return sorted(m.name for m in pkgutil.iter_modules(hysfuzz.__path__)
                  if not m.name.startswith("_") and m.name != "cli")  # the CLI has its page, docs/guide/cli.md


def test_every_package_and_module_has_its_api_page():
    import yaml

    nav = yaml.load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"), Loader=yaml.BaseLoader)["nav"]
    api_nav = next(entry["API reference"] for entry in nav if "API reference" in entry)
    assert isinstance(api_nav, list), "the API reference is one page, not a section of pages"
    in_nav = {page for entry in api_nav for page in entry.values()}
    index = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    pages = {p.stem for p in (ROOT / "docs" / "api").glob("*.md")}
    assert "api.md" in in_nav
    for name in ["hysfuzz", *_api_modules()]:
        page = (ROOT / "docs" / "api" / f"{name}.md")
        ident = "hysfuzz" if name == "hysfuzz" else f"hysfuzz.{name}"
        assert page.is_file(), f"{ident} has no API page docs/api/{name}.md"
        assert f"api/{name}.md" in in_nav, f"docs/api/{name}.md is not in the nav"
        assert f"(api/{name}.md)" in index, f"docs/api.md does not list docs/api/{name}.md"
        assert f"::: {ident}\n" in page.read_text(encoding="utf-8"), f"docs/api/{name}.md does not render {ident}"
    assert pages <= {"hysfuzz", *_api_modules()}, f"API pages of no module: {pages - {'hysfuzz', *_api_modules()}}"


def test_api_pages_have_summary_tables(site):
    page = (site / "api" / "simulation" / "index.html").read_text(encoding="utf-8")
    assert 'doc-section-title">Functions:' in page
    assert re.search(r'<td><code><a [^>]*href="#hysfuzz\.simulation\.run\.simulate">simulate</a></code></td>', page)


# ------------------------------------------------------------------------------------------------------------
# The site reads offline (issue #28): MathJax ships with it (tools/mkdocs_hooks.py copies django-static-mathjax's
# MathJax 3), the theme uses the system's fonts, and no page loads a script, stylesheet or font from elsewhere.
EXTERNAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:)?//", re.I)


def external_assets(html: str) -> list[str]:
    """The URLs of other hosts a page loads (scripts, stylesheets, fonts, preconnects, images, CSS imports)."""
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(html, "html.parser")
    urls = [tag.get("src", "") for tag in soup.find_all(["script", "img", "iframe"])]
    urls += [tag.get("href", "") for tag in soup.find_all("link")]
    css = " ".join(s.get_text() for s in soup.find_all("style"))
    urls += re.findall(r"""(?:@import\s+(?:url\()?|url\()\s*["']?([^"')\s]+)""", css)
    return sorted({u for u in urls if EXTERNAL.match(u.strip()) and not u.strip().startswith("data:")})


def test_external_asset_is_detected():
    assert external_assets('<script src="https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js"></script>'
                           '<link rel="preconnect" href="https://fonts.gstatic.com" crossorigin>'
                           '<style>@import url("//fonts.googleapis.com/x")</style>') == [
        "//fonts.googleapis.com/x", "https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js",
        "https://fonts.gstatic.com"]
    assert external_assets('<script src="../javascripts/mathjax/tex-mml-chtml.js"></script>'
                           '<a href="https://github.com/">a link is not loaded</a><img src="data:image/png;base64,">'
                           '<link rel="stylesheet" href="../assets/stylesheets/main.css">') == []


def test_the_site_loads_nothing_from_other_hosts_and_ships_mathjax(site):
    found = pages_where(site, external_assets)
    assert not found, f"pages that load from other hosts: {dict(list(found.items())[:5])}"
    theory = (site / "theory" / "index.html").read_text(encoding="utf-8")
    assert '<script src="../javascripts/mathjax/tex-mml-chtml.js"></script>' in theory
    mathjax = site / "javascripts" / "mathjax"
    # what the component loads at run time: a TeX extension on demand, the CHTML fonts, and MathJax's licence
    for rel in ("tex-mml-chtml.js", "input/tex/extensions/boldsymbol.js",
                "output/chtml/fonts/woff-v2/MathJax_Main-Regular.woff", "LICENSE"):
        assert (mathjax / rel).is_file(), f"the site lacks MathJax's {rel}"
    assert "Apache License" in (mathjax / "LICENSE").read_text(encoding="utf-8")


# ------------------------------------------------------------------------------------------------------------
# Every relative link of the BUILT site resolves (issue #28): mkdocs --strict checks the Markdown pages' links,
# not the notebook pages', which mkdocs-jupyter writes as HTML. A link resolves to a file of the site (a folder
# to its index.html) and, with a #fragment, to an element of that page with that id (or a named anchor).
def _ids(html: str) -> set[str]:
    return set(re.findall(r'\b(?:id|name)="([^"]+)"', html))


def broken_links(site: Path) -> dict[str, list[str]]:
    """``{page: [links that resolve to nothing]}`` over every page of the built ``site``."""
    from html import unescape
    from urllib.parse import unquote, urlsplit

    from bs4 import BeautifulSoup

    ids: dict[Path, set[str]] = {}
    out: dict[str, list[str]] = {}
    for page in sorted(site.rglob("*.html")):
        soup = BeautifulSoup(page.read_text(encoding="utf-8"), "html.parser")
        for a in soup.find_all("a", href=True):
            href = unescape(a["href"]).strip()
            parts = urlsplit(href)
            if parts.scheme or href.startswith("//") or not href:
                continue
            if not parts.path:
                target = page
            elif parts.path.startswith("/"):  # the 404 page's links are from the site's root
                target = (site / unquote(parts.path).lstrip("/")).resolve()
            else:
                target = (page.parent / unquote(parts.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            ok = target.is_file()
            if ok and parts.fragment and target.suffix == ".html":
                if target not in ids:
                    ids[target] = _ids(target.read_text(encoding="utf-8"))
                ok = unquote(parts.fragment) in ids[target]
            if not ok:
                out.setdefault(page.relative_to(site).as_posix(), []).append(href)
    return out


def test_broken_link_is_detected(tmp_path):
    (tmp_path / "guide" / "plants").mkdir(parents=True)
    (tmp_path / "guide" / "plants" / "index.html").write_text('<h2 id="companion-form">x</h2>', encoding="utf-8")
    (tmp_path / "nb").mkdir()
    (tmp_path / "nb" / "index.html").write_text(
        '<a href="../guide/plants/">ok</a><a href="../guide/plants/#companion-form">ok</a><a href="#top">top</a>'
        '<a id="top" href="https://example.org/x">outside</a>'
        '<a href="../guide/plants.md">md</a><a href="../guide/plants/#no-such-anchor">anchor</a>', encoding="utf-8")
    assert broken_links(tmp_path) == {"nb/index.html": ["../guide/plants.md", "../guide/plants/#no-such-anchor"]}


def test_every_link_of_the_site_resolves(site):
    found = broken_links(site)
    assert not found, f"links that resolve to nothing: {found}"


def test_notebooks_link_the_pages_they_name():
    # a notebook names a page by a link to it (the site's URL), not as a file path of the repository
    import nbformat

    named = {}
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for cell in nbformat.read(path, as_version=4).cells:
            if cell.cell_type == "markdown":
                named.setdefault(path.name, []).extend(re.findall(r"`docs/[^`]*`|\]\([^)]*\.md(?:#[^)]*)?\)",
                                                                  cell.source))
    assert not {k: v for k, v in named.items() if v}, f"notebooks that name pages as files: {named}"


# ------------------------------------------------------------------------------------------------------------
# The tables of contents show a heading's maths as text (issue #28: "$\alpha$", "\(\theta_g(0) = 0\)" were shown
# as written): tools/mkdocs_hooks.py writes it with Unicode letters and sub/superscripts.
RAW_TEX = re.compile(r"\\[A-Za-z]+|\\[()\[\]]|\$")
TOC_LINK = re.compile(r'<a href="[^"]*" class="md-nav__link">\s*<span class="md-ellipsis">(.*?)</span>', re.S)


def toc_tex(html: str) -> list[str]:
    """The entries of a page's navigation and table of contents that hold raw TeX."""
    return [text.strip() for text in TOC_LINK.findall(html) if RAW_TEX.search(text)]


def test_toc_title_writes_maths_as_text():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        from mkdocs_hooks import toc_title
    finally:
        sys.path.remove(str(ROOT / "tools"))
    assert toc_title(r"Example 3: projection, because \(\theta_g(0) = 0\)") == \
        "Example 3: projection, because \u03b8<sub>g</sub>(0) = 0"
    assert toc_title(r"Fig. 2: the loops, for $\alpha &gt; 0$ and $\alpha < 0$") == \
        "Fig. 2: the loops, for \u03b1 &gt; 0 and \u03b1 &lt; 0"
    assert toc_title(r"$\dot x_1 = x_2^{2}$, $d(u) = \omega - c\,u$") == \
        "x\u0307<sub>1</sub> = x<sub>2</sub><sup>2</sup>, d(u) = \u03c9 \u2212 c u"
    page = '<a href="#a" class="md-nav__link">\n<span class="md-ellipsis">\n What {} do\n</span>'
    assert toc_tex(page.format("$\\alpha$")) == ["What $\\alpha$ do"]
    assert toc_tex(page.format(r"\(\theta_g\)")) == [r"What \(\theta_g\) do"]
    assert toc_tex(page.format(toc_title("$\\alpha$"))) == []


def test_no_toc_entry_holds_tex(site):
    found = {page.relative_to(site).as_posix(): toc_tex(page.read_text(encoding="utf-8"))
             for page in sorted(site.rglob("*.html"))}
    found = {k: v for k, v in found.items() if v}
    assert not found, f"toc entries with raw TeX: {found}"


# ------------------------------------------------------------------------------------------------------------
# Maths is typeset, not shown as code or raw TeX (issue #28). Two rules on the BUILT pages:
# * a code block without a language (an indented Markdown block, which Pygments leaves without token spans)
#   holds no formula line: x_{i+1}, y^(n), sum_i, V' = ..., <=, +-, ^T, ^-1 or dw/dt (a block with a language,
#   ```python or ```console, is code; a Markdown table row in a block is a program's output as it prints);
# * no raw TeX (\command, \( \), $...$) in a page's text outside MathJax's containers and code.
FORMULA = re.compile(r"\w_\{|\w\^\(|\bsum_|\w' = |<= |\+-|\^T\b|\^-1\b|\bd\w+/d\w+\b")
TEX_TEXT = re.compile(r"\\(?:[A-Za-z]{2,}|[()\[\]])|\$[^$\s](?:[^$]*[^$\s])?\$(?!\d)")
MATH_CONTAINERS = ("arithmatex", "jp-MarkdownOutput", "MathJax", "clipboard-copy-txt")  # the last: a cell's source


def maths_as_code(html: str) -> list[str]:
    """The formula lines of a page's code blocks without a language (see the rules above)."""
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(html, "html.parser")
    out = []
    for block in soup.select("article div.highlight"):
        if block.find("span", class_=True) or block.find_parent(class_="doc"):
            continue  # highlighted in a language (Pygments' token spans), or a docstring's example
        # a Markdown table row is a program's output as it prints (the reproduce table's column "RMS du/dt")
        out += [line.strip() for line in block.get_text().splitlines()
                if FORMULA.search(line) and not line.lstrip().startswith("|")]
    return out


def raw_tex(html: str) -> list[str]:
    """Raw TeX in a page's text outside MathJax's containers, code, scripts and styles."""
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(html, "html.parser")
    article = soup.find("article")
    if article is None:
        return []
    # inline code that holds a TeX command is maths written as code (`\oint w du`), else code is left alone
    found = [m[0] for code in article.find_all("code") if code.find_parent("pre") is None
             for m in re.finditer(r"\\[A-Za-z]{2,}", code.get_text())]
    for tag in article.find_all(["code", "pre", "script", "style"]):
        tag.decompose()
    for tag in article.find_all(class_=lambda c: c and any(m in c for m in MATH_CONTAINERS)):
        tag.decompose()
    return found + [m[0] for m in TEX_TEXT.finditer(article.get_text(" "))]


def test_maths_as_code_and_raw_tex_are_detected():
    page = ('<article><div class="highlight"><pre><code>z_i = x_i - y_r^(i-1) - alpha_{{i-1}}\n</code></pre></div>'
            '<div class="highlight"><pre><span></span><code><span class="n">a</span> = x[y &lt;= 1]</code></pre></div>'
            "<p>{}</p></article>")
    assert maths_as_code(page.format("")) == ["z_i = x_i - y_r^(i-1) - alpha_{i-1}"]
    assert raw_tex(page.format(r"closed (<code>\oint w du</code>) and \oint w du, $\alpha$")) == [
        r"\oint", r"\oint", r"$\alpha$"]
    assert raw_tex(page.format(r'<span class="arithmatex">\(\oint w\,du\)</span> costs $5 or $6')) == []


@pytest.mark.parametrize("rule", ["maths_as_code", "raw_tex"])
def test_no_maths_as_code_or_raw_tex_on_the_pages(site, rule):
    check = {"maths_as_code": maths_as_code, "raw_tex": raw_tex}[rule]
    # the API reference renders docstrings (checked above)
    found = pages_where(site, lambda html: check(html)[:4], skip="api")
    assert not found, f"{rule}: {found}"


def test_the_site_loads_its_stylesheet(site):
    # display equations scroll with their numbers instead of clipping "(1", wide tables scroll (issue #28)
    theory = (site / "theory" / "index.html").read_text(encoding="utf-8")
    assert '<link rel="stylesheet" href="../stylesheets/extra.css">' in theory
    css = (site / "stylesheets" / "extra.css").read_text(encoding="utf-8")
    assert re.search(r'div\.arithmatex > mjx-container\[display="true"\] \{[^}]*min-width: max-content', css)
    assert re.search(r"\.md-typeset__table \{[^}]*overflow-x: auto", css)
