"""The repository is self-contained: no mention of notes outside it, no Markdown link to a missing file."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the patterns are spelled in pieces so that this file does not itself match a plain search for them
OUTSIDE = re.compile("paper" + r"-notes|shared" + r"/notes|\.\./shared|notes/controllers\.md"
                     r"|(?<![\w/])controllers\.md`* sec" + "tion")
LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")


def _files():
    for sub in ("hysfuzz", "docs", "tests"):
        for p in (ROOT / sub).rglob("*"):
            if p.suffix in {".py", ".md", ".c", ".h", ".txt"} and p.name != Path(__file__).name:
                yield p
    yield ROOT / "README.md"


def test_no_mention_of_outside_notes():
    bad = [f"{p.relative_to(ROOT)}:{i}" for p in _files() for i, line in enumerate(p.read_text().splitlines(), 1)
           if OUTSIDE.search(line)]
    assert bad == []


def test_the_pattern_catches_what_it_must():
    assert OUTSIDE.search("see ``controllers.md`` sec" + "tion 2") and OUTSIDE.search("paper" + "-notes.md")
    assert not OUTSIDE.search("[controllers](guide/controllers.md)")


def _missing_links(path: Path, root: Path = ROOT) -> list[str]:
    out = []
    for target in LINK.findall(path.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("/"):
            continue  # URLs, absolute site paths
        full = (path.parent / target).resolve()
        if full.exists():
            continue
        docs = (root / "docs").resolve()
        # the site maps the repository's notebooks/ to docs/notebooks/ (tools/mkdocs_hooks.py)
        if full.is_relative_to(docs) and (root / full.relative_to(docs)).exists() and \
                full.relative_to(docs).parts[0] == "notebooks":
            continue
        out.append(f"{path.relative_to(root)} -> {target}")
    return out


def test_markdown_links_point_to_files_in_the_repository():
    pages = [*sorted((ROOT / "docs").rglob("*.md")), ROOT / "README.md"]
    assert [m for p in pages for m in _missing_links(p)] == []


def test_a_missing_link_is_caught(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("[a](nothere.md) [b](https://example.org) [c](p.md#x)")
    assert _missing_links(page, tmp_path) == ["p.md -> nothere.md"]
