"""docs/failure-modes.md lists only messages the code can raise.

Every backticked fragment in the first column of the page's message tables is cut at its placeholders
(``...``, ``[...]``, ``<...>``) and each literal piece of 6 characters or more must occur in the source
(hysfuzz/**/*.py, where a message is an f-string, so the pieces between the ``{...}`` fields are literal).
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "failure-modes.md"
MIN_PIECE = 6


def _source() -> str:
    text = "\n".join(p.read_text() for p in sorted((ROOT / "hysfuzz").rglob("*.py")))
    # f-string fields and implicit concatenation ("..." "...") must not split a message
    text = re.sub(r"\{[^{}\n]*\}", "\x00", text)
    return re.sub(r"\"\s*\n\s*f?\"", "", text)


def _fragments(page: str) -> list[str]:
    frags = []
    for line in page.splitlines():
        if not line.startswith("| `"):
            continue
        first = line.split(" | ")[0]
        frags.extend(re.findall(r"`([^`]+)`", first))
    return frags


def _pieces(fragment: str) -> list[str]:
    parts = re.split(r"\.\.\.|\[[^\]]*\]|<[^>]*>|\([^)]*\.\.\.[^)]*\)", fragment)
    return [p.strip(" ,;:") for p in parts if len(p.strip(" ,;:")) >= MIN_PIECE]


#: words of the page that stand for a value or a name the message fills in (n: plant order, m: rule count, ...)
_VALUE_WORDS = {"n", "m", "a", "b", "i"}


def _pattern(piece: str) -> str:
    """A regex for ``piece`` in the source: flexible spaces; its first word and the value words may be fields."""
    out = []
    for k, tok in enumerate(re.findall(r"\d[\w.+-]*|\w+|\s+|[^\w\s]", piece)):
        if tok.isspace():
            out.append(r"\s*")
        elif (k == 0 or tok in _VALUE_WORDS or tok[0].isdigit()) and tok[0].isalnum():
            out.append(f"(?:{re.escape(tok)}|\x00)")
        else:
            out.append(re.escape(tok))
    return "".join(out)


def _missing(page: str, source: str) -> list[str]:
    out = []
    for frag in _fragments(page):
        for piece in _pieces(frag):
            name, must, rest = piece.partition(" must ")  # the name before "must" may be one field ("{what}")
            if not re.search(_pattern(piece), source) and not (
                    must and re.search("\x00" + _pattern(must + rest).replace("(?:must|\x00)", "must"), source)):
                out.append(f"{frag!r}: {piece!r}")
    return out


def test_the_page_lists_messages():
    assert len(_fragments(PAGE.read_text())) >= 30


def test_every_listed_message_occurs_in_the_source():
    missing = _missing(PAGE.read_text(), _source())
    assert not missing, "docs/failure-modes.md lists messages the code cannot raise:\n" + "\n".join(missing)


def test_the_check_fails_for_a_made_up_message():
    page = "| `the flux capacitor must be charged` | means | change |\n| `T must be positive` | a | b |\n"
    assert _missing(page, _source()) == ["'the flux capacitor must be charged': 'the flux capacitor must be charged'"]
