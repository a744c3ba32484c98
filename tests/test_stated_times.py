"""The time of ``hysfuzz reproduce`` the pages state is one measurement (benchmarks/reproduce_time.py), everywhere."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("reproduce_time", ROOT / "benchmarks" / "reproduce_time.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _block(text: str, begin: str, end: str) -> str | None:
    m = re.search(re.escape(begin) + r"\n\n(.*?)\n" + re.escape(end), text, re.S)
    return None if m is None else m.group(1)


def test_every_page_states_the_stored_measurement():
    b = _bench()
    m = json.loads(b.DATA.read_text())
    assert m["wall_s"] > 0 and m["cpu"] and m["cores"] >= 1
    want = b.sentence(m)
    assert f"{m['wall_s']:.1f} s" in want and f"{m['cold_s']:.1f} s" in want and m["cpu"] in want  # both, machine
    for rel in b.PAGES:
        assert _block((ROOT / rel).read_text(), b.BEGIN, b.END) == want, rel
    # another figure fails the check
    assert b.sentence({**m, "wall_s": m["wall_s"] + 1.0}) != want
    assert b.sentence({**m, "cold_s": m["cold_s"] + 1.0}) != want


@pytest.mark.parametrize("rel", ["README.md", "docs/getting-started.md", "docs/index.md", "docs/guide/cli.md",
                                 "notebooks/04_comparison.ipynb"])
def test_no_other_time_is_stated_for_reproduce(rel):
    text = (ROOT / rel).read_text()
    stale = re.findall(r"reproduce.{0,300}?\babout \d+(?:\.\d+)? s\b", text, re.S)
    stale += re.findall(r"about \d+(?:\.\d+)? s for the six runs", text)
    assert not stale, stale
