"""Tests of hysfuzz.reproduction and ``hysfuzz reproduce``: every promised file, one record per run, the table."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from hysfuzz import OutputExistsError, ParameterError, examples, simulate
from hysfuzz.cli import main
from hysfuzz.reproduction import NOT_GIVEN, reproduce, settling_time, write_results_page

T_TEST = 2.0  # short horizon: the CLI default is the paper's 20 s
PAPER = {  # Tables 1 and 4 of the paper; Table 5 gives no numbers
    ("example1", "iafc"): 3.4384e-4, ("example1", "abc"): 7.5602e-4,
    ("example2", "iafc"): 8.5397e-5, ("example2", "abc"): 1.697e-4,
    ("example3", "iafc"): None, ("example3", "abc"): None,
}


def _expected_runs():
    return [(name, c) for name in examples.EXAMPLES for c in examples.get(name).controllers]


def _promised(out, names):
    files = {"table.md", "table.csv", "summary.json", "fig2_hysteresis_loop.png", "fig4_displacement.png"}
    files |= {f"{n}_{k}.png" for n in names for k in ("tracking", "control", "error", "loop")}
    return {out / f for f in files}


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "results"
    r = CliRunner().invoke(main, ["reproduce", "--out", str(out), "--json", "--T", str(T_TEST)])
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout), r


def test_cli_writes_every_promised_file(cli_run):
    out, summary, _ = cli_run
    promised = _promised(out, list(examples.EXAMPLES))
    assert set(out.iterdir()) == promised
    for p in promised:
        assert p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {str(p) for p in promised} == set(summary["files"].values())
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["records"] == summary["records"] and on_disk["wall_s"] > 0


def test_one_record_per_example_and_controller(cli_run):
    _, summary, _ = cli_run
    recs = summary["records"]
    assert [(r["example"], r["controller"]) for r in recs] == _expected_runs()
    if all("abc" in examples.get(n).controllers for n in examples.EXAMPLES):
        assert len(recs) == 6  # the promise once the ABC baseline is in every example
    for r in recs:
        for key in ("example", "controller", "mse", "mse_after_1s", "paper_mse", "wall_s"):
            assert key in r
        assert math.isfinite(r["mse"]) and r["mse"] > 0 and math.isfinite(r["mse_after_1s"])
        assert r["paper_mse"] == PAPER[r["example"], r["controller"]]
        assert r["T"] == T_TEST and r["status"] == "ok"
        if r["paper_mse"] is None:
            assert r["ratio"] is None
        else:
            assert r["ratio"] == pytest.approx(r["mse"] / r["paper_mse"])


def test_mse_equals_an_independent_run(cli_run):
    _, summary, _ = cli_run
    rec = summary["records"][0]
    res = simulate(examples.get(rec["example"]), rec["controller"], T=T_TEST)
    assert rec["mse"] == pytest.approx(float(np.mean((res.r[:, 0] - res.x[:, 0]) ** 2)), rel=1e-9)


def test_winners(cli_run):
    _, summary, _ = cli_run
    w = summary["winners"]
    assert w["example1"]["paper"] == "iafc" and w["example2"]["paper"] == "iafc"  # Tables 1 and 4
    assert w["example3"]["paper"] is None  # Table 5 gives no numbers
    for ex in examples.EXAMPLES:
        mine = {r["controller"]: r["mse"] for r in summary["records"] if r["example"] == ex}
        assert w[ex]["ours"] == (min(mine, key=mine.get) if len(mine) > 1 else None)


def test_table_markdown_and_csv(cli_run):
    out, summary, r = cli_run
    md = (out / "table.md").read_text().strip().splitlines()
    assert len(md) == 2 + len(summary["records"])
    assert md[0].startswith("| example | controller | MSE 0-2 s | MSE 1-2 s | reversals / s | TV(u) | RMS du/dt | "
                            "time at bound | mean u^2 | chattering | paper MSE |")  # the effort beside the MSE
    assert "ours / paper" in md[0] and "winner (ours)" in md[0] and "winner (paper)" in md[0]
    ex3 = [ln for ln in md if ln.startswith("| example3 |")]
    assert ex3 and all(NOT_GIVEN in ln for ln in ex3)
    with open(out / "table.csv") as fh:
        rows = list(csv.DictReader(fh))
    for row, rec in zip(rows, summary["records"], strict=True):
        assert (row["example"], row["controller"]) == (rec["example"], rec["controller"])
        assert float(row["mse"]) == rec["mse"]  # full precision
        assert row["paper_mse"] == (NOT_GIVEN if rec["paper_mse"] is None else repr(rec["paper_mse"]))
    assert "hysfuzz reproduce" in r.stderr  # the tqdm progress bar goes to stderr


def test_refuses_to_overwrite_before_running(cli_run, monkeypatch):
    out, _, _ = cli_run
    before = (out / "summary.json").read_bytes()

    def boom(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("simulated although the output exists")

    monkeypatch.setattr("hysfuzz.reproduction.runs.simulate", boom)
    with pytest.raises(OutputExistsError, match="force"):
        reproduce(out=out, progress=False, T=T_TEST)
    r = CliRunner().invoke(main, ["reproduce", "--out", str(out), "--T", str(T_TEST)])
    assert r.exit_code == 2
    assert r.stderr.strip().splitlines()[-1].startswith("hysfuzz reproduce: error:")
    assert (out / "summary.json").read_bytes() == before


def test_force_and_subset(tmp_path):
    rep = reproduce(out=tmp_path, progress=False, examples=["example1"], T=0.5, mode="sampled")
    ctrls = examples.example1().controllers
    assert [(r.example, r.controller) for r in rep.records] == [("example1", c) for c in ctrls]
    assert set(tmp_path.iterdir()) == _promised(tmp_path, ["example1"])
    rep2 = reproduce(out=tmp_path, progress=False, examples=["example1"], T=0.5, mode="sampled", force=True)
    assert rep2.records[0].mse == rep.records[0].mse  # deterministic
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_bad_arguments_fail_before_work(tmp_path):
    with pytest.raises(ParameterError, match="mode"):
        reproduce(mode="fast", out=tmp_path / "x")
    with pytest.raises(ParameterError, match="example must be one of"):
        reproduce(examples=["example7"], out=tmp_path / "x")
    with pytest.raises(ParameterError, match="T must be positive"):
        reproduce(T=-1.0, out=tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_results_page(tmp_path):
    quick = dict(progress=False, examples=["example1"], T=0.5, mode="sampled")
    rep = reproduce(**quick)  # no files: a page needs written figures
    with pytest.raises(ParameterError, match="no figures"):
        write_results_page(rep, tmp_path / "docs")
    rep = reproduce(out=tmp_path / "res", **quick)
    page = write_results_page(rep, tmp_path / "docs", sensitivity=True, ranking=False)
    text = page.read_text()
    assert text.startswith("# Results")
    assert rep.markdown().strip() in text
    assert rep.unbounded is not None and rep.unbounded.markdown().strip() in text  # the table beside it
    assert "without the input bound" in text and "u_s = 10" in text
    for key in ("Horizon", "Seeds", "Table 2", "u' handling", "ABC reconstruction", "seed 3"):
        assert key in text
    for p in rep.figures.values():
        assert f"img/results/{p.name}" in text
        assert (tmp_path / "docs" / "img" / "results" / p.name).read_bytes() == p.read_bytes()
    assert "continuous mode (table: sampled)" in text  # the sensitivity table covers the other mode
    with pytest.raises(OutputExistsError):
        write_results_page(rep, tmp_path / "docs", sensitivity=False)


def test_settling_time_of_a_known_signal():
    class R:  # e1 = y_m - y = exp(-t): below 10 % of peak |y_m| = 1 from t = ln 10 on
        t = np.linspace(0.0, 5.0, 50001)
        y_ref = np.sin(t) * 0 + 1.0
        e = np.exp(-t)

    assert settling_time(R, 0.1) == pytest.approx(np.log(10.0), abs=2e-4)


def test_generic_over_the_controllers_of_a_scenario(tmp_path):
    """A scenario with two controllers (a retuned IAFC standing in under the name "abc"): two records, the lower
    MSE wins, both on every figure, and the paper's ABC number of Table 1 is picked up by name."""
    sc = examples.example1()
    sc = sc.replace(controllers={**sc.controllers, "abc": sc.controller("iafc").replace(gamma1=5.0)})
    rep = reproduce(out=tmp_path, progress=False, examples=[sc], T=0.5, mode="sampled")
    assert [r.controller for r in rep.records] == ["iafc", "abc"]
    by = {r.controller: r for r in rep.records}
    assert by["abc"].paper_mse == PAPER["example1", "abc"]
    assert rep.winners()["example1"] == {"ours": min(by, key=lambda c: by[c].mse), "paper": "iafc"}
    assert by["iafc"].mse != by["abc"].mse
    from hysfuzz import plots

    fig = plots.plot_tracking(*(rep.results["example1", c] for c in ("iafc", "abc")), labels=["IAFC", "ABC"])
    assert len(fig.axes[0].get_lines()) == 3
    np.testing.assert_array_equal(fig.axes[0].get_lines()[2].get_ydata(), rep.results["example1", "abc"].y)
    assert (tmp_path / "example1_tracking.png").exists()


def _labels(md: str, example: str) -> set[str]:
    """The choice column of a ranking table's rows of ``example``, digits blanked (the horizon varies)."""
    import re

    from hysfuzz.reproduction.ranking import RANKING_HEADER

    block = md[md.index(RANKING_HEADER):].split("\n\n")[0]  # the ranking table only
    rows = [ln.split("|")[1:-1] for ln in block.splitlines() if ln.startswith(f"| {example} |")]
    assert rows and all(len(r) == 11 for r in rows)
    return {re.sub(r"[0-9.]+", "#", r[1].strip()) for r in rows}


def test_ranking_table_regenerated_at_test_size_matches_the_page():
    """The ranking of docs/results.md, regenerated on example 1 over 0-1.5 s: same columns, every choice of the
    short run on the page, the flags follow the winners, and the conclusion names exactly the flipped rows."""
    from pathlib import Path

    from hysfuzz.reproduction.ranking import RANKING_HEADER, ranking_conclusion, ranking_markdown, ranking_runs

    rows = ranking_runs(["example1"], mode="continuous", T=1.5)
    md = ranking_markdown(rows)
    base = rows[0]
    assert base["choice"].startswith("default") and base["iafc"] is not None and base["abc"] is not None
    for r in rows:
        assert r["flips"] == (r["winner"] is not None and r["winner"] != base["winner"])
    assert {r["choice"] for r in rows} >= {"MSE over 1-1.5 s", "no input bound (u_max = inf)", "seed 1 (default 0)"}
    page = (Path(__file__).resolve().parents[1] / "docs" / "results.md").read_text()
    assert RANKING_HEADER in page
    assert _labels(md, "example1") <= _labels(page, "example1")
    assert not _labels(md.replace("seed 1 ", "seed one "), "example1") <= _labels(page, "example1")  # stale: fails
    # a flipped row is named by the conclusion, an unflipped one is not
    fake = [dict(r) for r in rows]
    fake[1].update(flips=True, winner="iafc" if base["winner"] == "abc" else "abc")
    assert fake[1]["choice"] in ranking_conclusion(fake)
    assert "No single choice flips" in ranking_conclusion([dict(r, flips=False) for r in rows])
