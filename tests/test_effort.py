"""The control-effort measures of hysfuzz.simulation.effort, against hand-made inputs and independent numpy."""

from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import invoke

from hysfuzz import examples, simulate
from hysfuzz.simulation.effort import (
    AT_BOUND_REL_TOL,
    CHATTER_FRACTION,
    EFFORT_KEYS,
    chattering_rate,
    effort,
    is_chattering,
    reversals,
)


def test_hand_made_sequence_exact_values():
    # u = 0, 1, 3, 2, 2, -1 on t = 0, 0.5, 1, 2, 3, 4: increments 1, 2, -1, 0, -3 over steps .5, .5, 1, 1, 1
    t = np.array([0.0, 0.5, 1.0, 2.0, 3.0, 4.0])
    u = np.array([0.0, 1.0, 3.0, 2.0, 2.0, -1.0])
    m = effort(t, u, u_max=3.0)
    assert list(m) == list(EFFORT_KEYS)
    assert m["tv_u"] == 7.0  # 1 + 2 + 1 + 0 + 3
    assert reversals(u) == 1 and m["reversals_per_s"] == 0.25  # one reversal (up to down; the 0 step is dropped)
    # du/dt = 2, 4, -1, 0, -3 over the steps: sum (du/dt)^2 dt = 2 + 8 + 1 + 0 + 9 = 20, over 4 s
    assert m["rms_du"] == pytest.approx(np.sqrt(20.0 / 4.0), rel=1e-15)
    # |u| = 3 at t = 1 (held over [1, 2)): 1 s of 4
    assert m["time_at_bound"] == 0.25
    assert m["mean_u2"] == pytest.approx((0 + 1 + 9 + 4 + 4 + 1) / 6.0, rel=1e-15)
    # 1 reversal in 5 intervals is 0.2 of the intervals: above CHATTER_FRACTION = 0.1
    assert chattering_rate(t) == pytest.approx(CHATTER_FRACTION * 5 / 4.0)
    assert m["chattering"] is True
    # the checks compare: a wrong value fails them
    assert effort(t, u + np.array([0, 0, 0, 0, 0, 1.0]), 3.0)["tv_u"] != 7.0


def test_no_bound_and_tolerance_of_the_bound():
    t = np.linspace(0.0, 1.0, 11)
    u = np.full(11, 10.0 * (1.0 - 0.5 * AT_BOUND_REL_TOL))  # within the tolerance of the bound
    assert effort(t, u, 10.0)["time_at_bound"] == 1.0
    assert effort(t, u, 10.0 * (1.0 + 2 * AT_BOUND_REL_TOL))["time_at_bound"] == 0.0  # outside it
    assert effort(t, u, None)["time_at_bound"] is None
    assert effort(t, u, float("inf"))["time_at_bound"] is None
    m = effort(t, u, None)
    assert m["tv_u"] == 0.0 and m["reversals_per_s"] == 0.0 and m["rms_du"] == 0.0 and m["chattering"] is False


def test_bang_bang_at_the_bound_chatters_a_slow_sine_does_not():
    t = np.arange(2001) * 1e-3
    bang = np.where(np.arange(2001) % 2 == 0, 10.0, -10.0)  # +-10 every sample
    m = effort(t, bang, 10.0)
    assert reversals(bang) == 1999 and m["reversals_per_s"] == pytest.approx(1999 / 2.0)
    assert m["tv_u"] == 2000 * 20.0 and m["time_at_bound"] == 1.0 and m["mean_u2"] == 100.0
    assert m["rms_du"] == pytest.approx(20.0 / 1e-3)
    assert m["chattering"] is True
    # held at each bound for 5 samples: 1 swing in 5 intervals, still a tenth+ of the sample rate
    held = np.where((np.arange(2001) // 5) % 2 == 0, 10.0, -10.0)
    assert effort(t, held, 10.0)["chattering"] is True
    # held for 20 samples: one swing in 20 intervals, below the rate
    slow = np.where((np.arange(2001) // 20) % 2 == 0, 10.0, -10.0)
    assert effort(t, slow, 10.0)["chattering"] is False
    sine = 5.0 * np.sin(2 * np.pi * t)  # extrema at 0.25, 0.75, 1.25, 1.75 s
    ms = effort(t, sine, 10.0)
    assert reversals(sine) == 4 and ms["chattering"] is False and ms["time_at_bound"] == 0.0
    assert is_chattering(None, t) is None


def test_metrics_of_a_real_run_against_numpy():
    sc = examples.example1()
    res = simulate(sc, "iafc", mode="sampled", T=2.0)
    m = res.metrics()
    u = res.u
    assert res.u_max == 10.0
    assert m["tv_u"] == pytest.approx(np.abs(np.diff(u)).sum(), rel=1e-12)
    assert m["rms_du"] == pytest.approx(np.sqrt(np.mean((np.diff(u) / 1e-3) ** 2)), rel=1e-9)
    assert m["mean_u2"] == pytest.approx(np.mean(u**2), rel=1e-12)
    d = np.diff(u)
    d = d[np.abs(d) > 1e-9 * np.abs(u).max()]
    assert m["reversals_per_s"] == pytest.approx(np.sum(np.sign(d[1:]) != np.sign(d[:-1])) / 2.0)
    assert m["time_at_bound"] == pytest.approx(np.mean(np.abs(u[:-1]) >= 10.0 * (1 - AT_BOUND_REL_TOL)))
    assert m["chattering"] is False
    # without a bound there is none to be at
    free = simulate(sc.replace(u_max=float("inf")), "iafc", mode="sampled", T=2.0)
    assert free.u_max is None and free.metrics()["time_at_bound"] is None


def test_reversals_reexported_where_it_was():
    from hysfuzz.reproduction import metrics

    assert metrics.reversals is reversals


# -- chattering named (#27 item 2) ---------------------------------------------------------------------------
def test_example2_abc_at_the_papers_bound_chatters_example1_iafc_does_not():
    import json

    r = invoke(["run", "example2", "--controller", "abc", "--mode", "sampled", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["chattering"] is True and out["metrics"]["chattering"] is True
    assert out["reversals_per_s"] > chattering_rate(np.arange(20001) * 1e-3) == pytest.approx(100.0)
    assert out["time_at_bound"] > 0.9  # and it rides the bound
    for key in ("reversals", "max_abs_u", "mse", "ratio"):  # the keys that were there stay
        assert key in out
    txt = invoke(["run", "example2", "--controller", "abc", "--mode", "sampled"])
    warn = [ln for ln in txt.stderr.splitlines() if "chattering" in ln]
    assert len(warn) == 1 and warn[0].startswith("note: chattering: u reverses"), txt.stderr
    quiet = invoke(["run", "example1", "--mode", "sampled"])
    assert quiet.exit_code == 0 and "chattering" not in quiet.stderr
    out1 = json.loads(invoke(["run", "example1", "--mode", "sampled", "--json"]).stdout)
    assert out1["chattering"] is False and out1["metrics"]["chattering"] is False
    assert out1["reversals_per_s"] < chattering_rate(np.arange(20001) * 1e-3) / 10


def test_example2_abc_chatters_in_continuous_mode_too():
    res = simulate(examples.example2(), "abc", mode="continuous", T=1.0)
    m = res.metrics()
    assert m["chattering"] is True and m["reversals_per_s"] > 100.0


def test_reproduce_tables_carry_the_effort_beside_the_mse():
    import csv
    import io
    import json

    from hysfuzz.reproduction import reproduce

    rep = reproduce(mode="sampled", T=1.0, examples=["example2"], progress=False, unbounded=False)
    by = {r.controller: r for r in rep.records}
    res = rep.results["example2", "abc"]
    assert by["abc"].tv_u == pytest.approx(np.abs(np.diff(res.u)).sum()) and by["abc"].chattering is True
    assert by["iafc"].chattering is False
    md = rep.markdown().splitlines()
    head = [c.strip() for c in md[0].strip("|").split("|")]
    i = head.index("MSE 1-1 s")
    assert head[i + 1:i + 7] == ["reversals / s", "TV(u)", "RMS du/dt", "time at bound", "mean u^2", "chattering"]
    abc_row = [c.strip() for c in md[3].strip("|").split("|")]
    assert abc_row[1] == "abc" and abc_row[i + 6] == "**yes**" and abc_row[i + 2] == f"{by['abc'].tv_u:.4g}"
    rows = list(csv.DictReader(io.StringIO(rep.csv())))
    assert float(rows[1]["tv_u"]) == by["abc"].tv_u and rows[1]["chattering"] == "true"
    summary = json.loads(json.dumps(rep.to_dict()))
    assert summary["records"][1]["reversals_per_s"] == by["abc"].reversals_per_s
    assert summary["records"][1]["reversals"] == by["abc"].reversals  # the old key stays


def test_the_reversal_counts_docs_limits_states_are_the_runs():
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "limits.md").read_text()
    counts = {c: [reversals(simulate(examples.get(ex), c, mode="sampled").u) for ex in ("example1", "example2",
                                                                                           "example3")]
              for c in ("iafc", "abc")}
    m = re.search(r"IAFC reverses u (\d+), (\d+) and (\d+) times .*?ABC with the paper's bound u_s = 10 (\d+), "
                  r"(\d+) and (\d+) times", page, re.S)
    assert m is not None
    assert [int(v) for v in m.groups()] == counts["iafc"] + counts["abc"], counts
    rate = 1000.0 * CHATTER_FRACTION
    assert max(counts["iafc"]) / 20.0 < rate < min(counts["abc"][1:]) / 20.0  # the line between them


# -- the ranking study with effort, and the matched-effort comparison --------------------------------------
def test_matched_effort_bisection_meets_the_iafcs_budget_and_the_next_k_does_not():
    from hysfuzz.reproduction.ranking import (
        MATCHED_HEADER,
        _scaled_abc,
        matched_effort_conclusion,
        matched_effort_markdown,
        matched_effort_runs,
    )

    (row,) = matched_effort_runs(["example2"], T=2.0)
    sc = examples.example2().replace(T=2.0)
    iafc = simulate(sc, "iafc", mode="sampled", T=2.0)
    budget = effort(iafc.t, iafc.u, 10.0)
    assert row["iafc_effort"] == budget and row["abc_effort"]["chattering"] is True
    assert row["k"] is not None and row["k"] < row["k_over"] <= 1.0
    abc = sc.controller("abc")
    at_k = simulate(sc, _scaled_abc(abc, row["k"]), mode="sampled", T=2.0)
    e = effort(at_k.t, at_k.u, 10.0)
    assert e == row["matched_effort"] and at_k.mse() == row["matched"]
    assert e["reversals_per_s"] <= budget["reversals_per_s"] and e["tv_u"] <= budget["tv_u"]
    over = simulate(sc, _scaled_abc(abc, row["k_over"]), mode="sampled", T=2.0)
    eo = effort(over.t, over.u, 10.0)
    assert eo["reversals_per_s"] > budget["reversals_per_s"] or eo["tv_u"] > budget["tv_u"]  # the bracket's top
    assert _scaled_abc(abc, 0.5).c.tolist() == [0.5 * c for c in abc.c]
    assert _scaled_abc(abc, 0.5).robust_eps == 2 * abc.robust_eps
    md = matched_effort_markdown([row])
    assert md.startswith(MATCHED_HEADER) and f"{row['k']:.3g}" in md
    assert "example2: with its gains scaled by" in matched_effort_conclusion([row])
    assert "no gain scale" in matched_effort_conclusion([dict(row, k=None)])


def test_ranking_rows_carry_each_runs_effort_and_name_the_chattering_winner():
    from hysfuzz.reproduction.ranking import ranking_conclusion, ranking_markdown, ranking_runs

    rows = ranking_runs(["example2"], mode="sampled", T=1.5)
    base = rows[0]
    res = simulate(examples.example2().replace(T=1.5), "abc", mode="sampled", T=1.5)
    assert base["abc_effort"] == effort(res.t, res.u, 10.0) and base["abc_effort"]["chattering"] is True
    assert base["winner"] == "abc"
    line = ranking_markdown(rows).splitlines()[2]
    assert f"| {base['abc_effort']['reversals_per_s']:.3g} (chatters) | {base['abc_effort']['tv_u']:.3g} |" in line
    assert "the lower MSE belongs to a run that chatters" in ranking_conclusion(rows)
    calm = [dict(r, abc_effort=dict(r["abc_effort"] or {}, chattering=False)) for r in rows]
    assert "chatters" not in ranking_conclusion(calm)


def test_results_page_states_the_winners_effort_and_the_matched_effort_table(tmp_path):
    from hysfuzz.reproduction import reproduce, write_results_page
    from hysfuzz.reproduction.ranking import MATCHED_HEADER, RANKING_HEADER

    rep = reproduce(out=tmp_path / "res", progress=False, examples=["example2"], T=0.5, mode="sampled")
    text = write_results_page(rep, tmp_path / "docs", sensitivity=False, ranking=True).read_text()
    abc = {r.controller: r for r in rep.records}["abc"]
    assert "**abc** has the lower MSE" in text
    assert f"with u reversing {abc.reversals_per_s:.3g} times per s and TV(u) = {abc.tv_u:.3g}" in text
    assert "it **chatters**" in text
    assert RANKING_HEADER in text and "### The MSE at matched effort" in text and MATCHED_HEADER in text
