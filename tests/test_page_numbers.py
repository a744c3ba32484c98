"""Numbers typed into the README and the getting-started page, checked against the code that produces them."""

from __future__ import annotations

import re
from pathlib import Path

import hysfuzz

ROOT = Path(__file__).resolve().parents[1]


def _short(v: float) -> str:
    """``5.6e-4`` (the pages' two-digit form) of a number."""
    m, e = f"{v:.1e}".split("e")
    return f"{m}e{int(e)}"


def test_quick_start_mse_on_readme_and_getting_started():
    sc = hysfuzz.examples.example1()
    res = hysfuzz.simulate(sc, "iafc", mode="continuous")  # the quick start's run, as printed on both pages
    mse, after = res.mse(), res.mse(after=1.0)
    paper = f"{sc.paper_mse['iafc']:.4e}".replace("e-04", "e-4")
    readme = (ROOT / "README.md").read_text()
    start = (ROOT / "docs" / "getting-started.md").read_text()
    assert f"It prints an MSE of about {_short(mse)} (the paper's Table 1: {paper};" in readme
    assert f"This prints an MSE of about `{_short(mse)}` over 0-20 s (the paper's Table 1 gives `{paper}`;" in start
    m = re.search(r"and below `([0-9.e-]+)` after\s+the\s+first second", start)
    assert m is not None and after < float(m.group(1))
    # the checks compare: another number would fail them
    assert f"about {_short(2 * mse)} " not in readme
    assert _short(5.566e-4) == "5.6e-4" and _short(1.2e-3) == "1.2e-3"
