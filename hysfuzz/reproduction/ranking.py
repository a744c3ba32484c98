"""Which unpublished choice flips the ranking IAFC vs ABC: every choice varied one at a time.

The paper ranks the IAFC above the ABC on every example; our runs rank them the other way
(``docs/results.md``). The choices the paper does not publish are varied here one at a time from the
examples' defaults, and for each the lower-MSE controller is compared with the default's:

- the input bound (the default u_max = u_s = 10 against none),
- the ABC's unstated gain c_2 (the examples use c_2 = c_1) and rho_hat(0) (the examples: 1/(g(x0, 0) c);
  the constructor's default 1),
- the seed of example 1's theta_f(0), theta_g(0) and the stand-in for example 2's missing Table 2,
- the start and end of the MSE (34) (0-20 s against 1-20 s and 0-10 s) and its output grid (1 ms against
  10 ms), computed from the default runs,
- the simulation mode (continuous against the 1 ms sampled loop the C code runs).

:func:`ranking_runs` measures, :func:`ranking_markdown` prints the table and :func:`ranking_conclusion`
states what the numbers say; ``scripts/ranking.py`` runs it at full size and writes the block of the results
page and of ``docs/abc.md`` (:func:`c2_runs`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import examples as _examples
from ..scenario import Scenario
from ..simulation import simulate
from ..simulation.effort import effort

__all__ = ["ranking_runs", "ranking_markdown", "ranking_conclusion", "c2_runs", "c2_markdown", "matched_effort_runs",
           "matched_effort_markdown", "matched_effort_conclusion", "effort_text", "MATCH_K_MIN", "MATCH_STEPS"]


def _mse(res: Any, t0: float = 0.0, t1: float = math.inf, every: int = 1) -> float | None:
    if res.status != "ok":
        return None
    t, e = res.t[::every], res.e[::every]
    m = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    return float(np.mean(e[m] ** 2)) if np.any(m) else None


def _effort(res: Any) -> dict[str, Any] | None:
    """The effort of a whole run (:mod:`hysfuzz.simulation.effort`; None: it failed)."""
    return effort(res.t, res.u, res.u_max) if res.status == "ok" and res.t.size > 1 else None


def _run(sc: Scenario, ctrl: Any, mode: str, T: float, dt: float) -> Any:
    return simulate(sc, ctrl, mode=mode, T=T, dt=dt, raise_on_failure=False)


def _winner(iafc: float | None, abc: float | None) -> str | None:
    if iafc is None or abc is None:
        return None
    return "iafc" if iafc < abc else "abc"


def ranking_runs(
    examples: Sequence[str] = ("example1", "example2", "example3"),
    *,
    mode: str = "continuous",
    T: float = 20.0,
    dt: float = 1e-3,
) -> list[dict[str, Any]]:
    """The IAFC's and the ABC's MSE (34) per example under each unpublished choice, one at a time.

    Parameters
    ----------
    examples : sequence of str
        Names in :data:`hysfuzz.examples.EXAMPLES`.
    mode : {"continuous", "sampled"}
        Mode of the default runs (the "mode" row runs the other one).
    T, dt : float
        Horizon and output grid (s). The "0-10 s" row needs T > 10 and the "1-20 s" row T > 1 (else they are
        left out).

    Returns
    -------
    list of dict
        ``choice``, ``example``, ``iafc``, ``abc`` (MSE, None: failed), ``winner`` and ``flips`` (the winner
        differs from the default's), ``iafc_effort`` and ``abc_effort`` (:func:`hysfuzz.simulation.effort.effort`
        of the whole run behind each MSE, on its output grid; None: failed).
    """
    rows: list[dict[str, Any]] = []
    other = "sampled" if mode == "continuous" else "continuous"
    for name in examples:
        sc = _examples.EXAMPLES[name]().replace(T=T)
        iafc, abc = sc.controller("iafc"), sc.controller("abc")
        base = {c: _run(sc, sc.controller(c), mode, T, dt) for c in ("iafc", "abc")}

        def add(choice: str, ri: Any, ra: Any, t0: float = 0.0, t1: float = math.inf, every: int = 1,
                name: str = name) -> None:
            mi, ma = _mse(ri, t0, t1, every), _mse(ra, t0, t1, every)
            rows.append({"choice": choice, "example": name, "iafc": mi, "abc": ma, "winner": _winner(mi, ma),
                         "iafc_effort": _effort(ri), "abc_effort": _effort(ra)})

        add(f"default ({mode}, u_max = {sc.u_max:g}, MSE 0-{T:g} s, 1 ms)", base["iafc"], base["abc"])
        if T > 1.0:
            add(f"MSE over 1-{T:g} s", base["iafc"], base["abc"], 1.0)
        if T > 10.0:
            add("MSE over 0-10 s", base["iafc"], base["abc"], 0.0, 10.0)
        every = max(1, int(round(1e-2 / dt)))
        add(f"MSE on a {every * dt * 1e3:g} ms grid", base["iafc"], base["abc"], every=every)
        free = sc.replace(u_max=math.inf, du_max=math.inf)
        add("no input bound (u_max = inf)", _run(free, iafc, mode, T, dt), _run(free, abc, mode, T, dt))
        c1 = float(abc.c[0])
        if abc.n > 1:
            for c2 in (c1 / 5.0, 5.0 * c1):
                a2 = abc.replace(c=[c1, *([c2] * (abc.n - 1))])
                add(f"ABC c_2 = {c2:g} (default c_1 = {c1:g})", base["iafc"], _run(sc, a2, mode, T, dt))
        add(f"ABC rho_hat(0) = 1 (default {float(abc.rho_hat0):.3g})", base["iafc"],
            _run(sc, abc.replace(rho_hat0=1.0), mode, T, dt))
        if name == "example1":
            for seed in (1, 2):
                s2 = _examples.example1(seed=seed).replace(T=T)
                add(f"seed {seed} (default 0)", _run(s2, s2.controller("iafc"), mode, T, dt), base["abc"])
        if name == "example2":
            s2 = _examples.example2(theta_f0="uniform").replace(T=T)
            add("theta_f(0) uniform in [0, 1] (Table 2 stand-in; default 0)",
                _run(s2, s2.controller("iafc"), mode, T, dt), base["abc"])
        add(f"{other} mode (Ts = {dt * 1e3:g} ms)" if other == "sampled" else f"{other} mode",
            _run(sc, iafc, other, T, dt), _run(sc, abc, other, T, dt))
    ref = {r["example"]: r["winner"] for r in rows if r["choice"].startswith("default")}
    for r in rows:
        r["flips"] = r["winner"] is not None and r["winner"] != ref[r["example"]]
    return rows


def _sci(v: float | None) -> str:
    return "failed" if v is None else f"{v:.3e}"


#: the header of :func:`ranking_markdown` (the page's table is checked against it)
RANKING_HEADER = ("| example | choice | MSE IAFC | MSE ABC | ABC / IAFC | lower | flips the ranking "
                  "| lower's reversals / s | lower's TV(u) | other's reversals / s | other's TV(u) |")


def effort_text(e: dict[str, Any] | None) -> tuple[str, str]:
    """Reversals per second and TV(u) of an effort dict as table cells (a chattering run is marked)."""
    if e is None:
        return "-", "-"
    rev = f"{e['reversals_per_s']:.3g}" + (" (chatters)" if e.get("chattering") else "")
    return rev, f"{e['tv_u']:.3g}"


def ranking_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The table of :func:`ranking_runs` in GitHub Markdown: ranked by MSE, with the winner's effort."""
    L = [RANKING_HEADER, "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        q = f"{r['abc'] / r['iafc']:.3g}" if r["iafc"] and r["abc"] is not None else "-"
        win = r["winner"]
        lose = None if win is None else ("abc" if win == "iafc" else "iafc")
        we = effort_text(r.get(f"{win}_effort")) if win else ("-", "-")
        le = effort_text(r.get(f"{lose}_effort")) if lose else ("-", "-")
        L.append(f"| {r['example']} | {r['choice']} | {_sci(r['iafc'])} | {_sci(r['abc'])} | {q} | "
                 f"{win or '-'} | {'**yes**' if r['flips'] else 'no'} | {we[0]} | {we[1]} | {le[0]} | {le[1]} |")
    return "\n".join(L) + "\n"


def ranking_conclusion(rows: Sequence[dict[str, Any]]) -> str:
    """What the table says, from its numbers only."""
    flips = [r for r in rows if r["flips"]]
    ratios = [r["abc"] / r["iafc"] for r in rows if r["iafc"] and r["abc"] is not None]
    span = f"{min(ratios):.3g}-{max(ratios):.3g}" if ratios else "n/a"
    failed = [r for r in rows if r["winner"] is None]
    txt = f"Over these {len(rows)} runs the ratio ABC / IAFC of the MSEs spans {span}. "
    if not flips:
        txt += "No single choice flips the ranking in any example"
    else:
        txt += "The ranking flips under: " + "; ".join(
            f"{r['choice']} ({r['example']}, ABC / IAFC {r['abc'] / r['iafc']:.3g})" for r in flips)
    txt += "."
    chat = [r for r in rows if r["winner"] and (r.get(f"{r['winner']}_effort") or {}).get("chattering")]
    if chat:
        txt += (f" In {len(chat)} of the {len(rows)} rows the lower MSE belongs to a run that chatters "
                "([actuator limits](limits.md#chattering)): " + "; ".join(
                    f"{r['example']}, {r['choice']}" for r in chat) + ".")
    if failed:
        txt += " No ranking where a run failed: " + "; ".join(f"{r['choice']} ({r['example']})" for r in failed) + "."
    return txt


def c2_runs(
    factors: Sequence[float] = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0),
    examples: Sequence[str] = ("example1", "example2", "example3"),
    *,
    mode: str = "continuous",
    T: float = 20.0,
    dt: float = 1e-3,
) -> list[dict[str, Any]]:
    """The ABC's MSE (34) and largest |u| against its unstated gain c_2 = factor * c_1 (the examples: c_2 = c_1).

    Returns
    -------
    list of dict
        ``example``, ``c2``, ``mse`` (None: failed), ``max_abs_u``, ``default`` (c_2 = c_1).
    """
    out = []
    for name in examples:
        sc = _examples.EXAMPLES[name]().replace(T=T)
        abc = sc.controller("abc")
        c1 = float(abc.c[0])
        for f in factors:
            c2 = f * c1
            res = _run(sc, abc.replace(c=[c1, *([float(c2)] * (abc.n - 1))]), mode, T, dt)
            ok = res.status == "ok"
            out.append({"example": name, "c2": float(c2), "mse": _mse(res),
                        "max_abs_u": float(np.max(np.abs(res.u))) if ok else None, "default": f == 1.0})
    return out


def c2_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The table of :func:`c2_runs` in GitHub Markdown."""
    L = ["| example | c_2 | MSE 0-T | max abs u (bound 10) |", "|---|---|---|---|"]
    for r in rows:
        c2 = f"{r['c2']:g}" + (" (default, = c_1)" if r["default"] else "")
        mu = "-" if r["max_abs_u"] is None else f"{r['max_abs_u']:.3g}"
        L.append(f"| {r['example']} | {c2} | {_sci(r['mse'])} | {mu} |")
    return "\n".join(L) + "\n"


# ------------------------------------------------------------------------------------------- matched effort
#: the smallest gain scale :func:`matched_effort_runs` tries
MATCH_K_MIN = 1.0 / 64.0
#: the bisection steps (on log k) of :func:`matched_effort_runs`
MATCH_STEPS = 6


def _scaled_abc(abc: Any, k: float) -> Any:
    """The ABC with every feedback gain of its law scaled by ``k``: c_i -> k c_i and, for the tanh robust term,
    its slope D/eps -> k D/eps (eps -> eps / k)."""
    kw: dict[str, Any] = {"c": [float(k * ci) for ci in abc.c]}
    if abc.robust == "tanh":
        kw["robust_eps"] = float(abc.robust_eps / k)
    return abc.replace(**kw)


def matched_effort_runs(
    examples: Sequence[str] = ("example1", "example2", "example3"),
    *,
    mode: str = "sampled",
    T: float = 20.0,
    dt: float = 1e-3,
) -> list[dict[str, Any]]:
    """The ABC's MSE (34) at the IAFC's effort: its gains lowered by bisection until its effort is at most the IAFC's.

    For each example the IAFC runs once; its reversals per second and total variation TV(u)
    (:mod:`hysfuzz.simulation.effort`) are the budget. The ABC's gains are scaled by k <= 1 (:func:`_scaled_abc`:
    c_i -> k c_i and the robust term's slope by k); k "meets the budget" when the run succeeds with reversals per
    second and TV(u) both at most the IAFC's. k = 1 is tried first (no tuning needed when it meets it); otherwise
    k is halved until it meets the budget (down to :data:`MATCH_K_MIN`; below, the row says not matched), and the
    largest k meeting it is then bisected on log k between that k and the next larger one tried
    (:data:`MATCH_STEPS` steps: k to 2^(1/64), about 1 %). The bisection assumes one crossing in that bracket;
    the row reports the runs it made.

    Parameters
    ----------
    examples : sequence of str
        Names in :data:`hysfuzz.examples.EXAMPLES` with both controllers.
    mode : {"sampled", "continuous"}
        Simulation mode (default sampled: the exported C's loop; the ABC's chattering runs near k = 1 cost tens of
        seconds each in the continuous mode).
    T, dt : float
        Horizon and sample time / output grid (s).

    Returns
    -------
    list of dict
        ``example``, ``iafc`` and ``abc`` (MSE at the defaults), ``iafc_effort`` and ``abc_effort`` (their
        effort), ``k`` (the gain scale found; None: not matched), ``matched`` (MSE of the ABC at k),
        ``matched_effort``, ``k_over`` (the smallest k tried above it, over the budget; absent when k = 1 or
        None), ``runs`` (ABC runs made).
    """
    out = []
    for name in examples:
        sc = _examples.EXAMPLES[name]().replace(T=T)
        abc = sc.controller("abc")
        ri, ra = _run(sc, sc.controller("iafc"), mode, T, dt), _run(sc, abc, mode, T, dt)
        ei, ea = _effort(ri), _effort(ra)
        row: dict[str, Any] = {"example": name, "mode": mode, "iafc": _mse(ri), "abc": _mse(ra), "iafc_effort": ei,
                               "abc_effort": ea, "k": None, "matched": None, "matched_effort": None, "runs": 1}

        def meets(e: dict[str, Any] | None, ei: dict[str, Any] | None = ei) -> bool:
            return (e is not None and ei is not None and e["reversals_per_s"] <= ei["reversals_per_s"]
                    and e["tv_u"] <= ei["tv_u"])

        if ei is None:
            out.append(row)
            continue
        if meets(ea):
            row.update(k=1.0, matched=row["abc"], matched_effort=ea)
            out.append(row)
            continue
        hi, lo, best = 1.0, None, None
        k = 0.5
        while k >= MATCH_K_MIN * (1 - 1e-12):
            r = _run(sc, _scaled_abc(abc, k), mode, T, dt)
            row["runs"] += 1
            if meets(_effort(r)):
                lo, best = k, r
                break
            hi, k = k, k / 2.0
        if lo is None:
            out.append(row)
            continue
        for _ in range(MATCH_STEPS):
            km = math.sqrt(lo * hi)
            r = _run(sc, _scaled_abc(abc, km), mode, T, dt)
            row["runs"] += 1
            if meets(_effort(r)):
                lo, best = km, r
            else:
                hi = km
        row.update(k=lo, k_over=hi, matched=_mse(best), matched_effort=_effort(best))
        out.append(row)
    return out


MATCHED_HEADER = ("| example | IAFC: MSE, reversals / s, TV(u) | ABC (defaults): MSE, reversals / s, TV(u) "
                  "| gain scale k | ABC at k: MSE, reversals / s, TV(u) | lower MSE at matched effort |")


def matched_effort_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The table of :func:`matched_effort_runs` in GitHub Markdown."""
    def cell(m: float | None, e: dict[str, Any] | None) -> str:
        rev, tv = effort_text(e)
        return f"{_sci(m)}, {rev}, {tv}"

    L = [MATCHED_HEADER, "|---|---|---|---|---|---|"]
    for r in rows:
        k = "not matched" if r["k"] is None else f"{r['k']:.3g}"
        win = _winner(r["iafc"], r["matched"]) or "-"
        L.append(f"| {r['example']} | {cell(r['iafc'], r['iafc_effort'])} | {cell(r['abc'], r['abc_effort'])} | "
                 f"{k} | {'-' if r['k'] is None else cell(r['matched'], r['matched_effort'])} | {win} |")
    return "\n".join(L) + "\n"


def matched_effort_conclusion(rows: Sequence[dict[str, Any]]) -> str:
    """What the matched-effort table says, from its numbers only."""
    parts = []
    for r in rows:
        if r["k"] is None or r["iafc"] is None or r["matched"] is None:
            parts.append(f"{r['example']}: no gain scale down to {MATCH_K_MIN:g} brings the ABC within the IAFC's "
                         "effort")
            continue
        w = _winner(r["iafc"], r["matched"])
        how = "already at the defaults" if r["k"] == 1.0 else f"with its gains scaled by {r['k']:.3g}"
        parts.append(f"{r['example']}: {how}, the ABC's MSE is {r['matched'] / r['iafc']:.3g} times the IAFC's "
                     f"(lower: {w})")
    return "At matched effort (reversals per second and TV(u) at most the IAFC's): " + "; ".join(parts) + "."
