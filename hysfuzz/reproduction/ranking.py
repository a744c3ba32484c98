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

__all__ = ["ranking_runs", "ranking_markdown", "ranking_conclusion", "c2_runs", "c2_markdown"]


def _mse(res: Any, t0: float = 0.0, t1: float = math.inf, every: int = 1) -> float | None:
    if res.status != "ok":
        return None
    t, e = res.t[::every], res.e[::every]
    m = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    return float(np.mean(e[m] ** 2)) if np.any(m) else None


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
        differs from the default's).
    """
    rows: list[dict[str, Any]] = []
    other = "sampled" if mode == "continuous" else "continuous"
    for name in examples:
        sc = _examples.EXAMPLES[name]().replace(T=T)
        iafc, abc = sc.controller("iafc"), sc.controller("abc")
        base = {c: _run(sc, sc.controller(c), mode, T, dt) for c in ("iafc", "abc")}

        def add(choice: str, mi: float | None, ma: float | None, name: str = name) -> None:
            rows.append({"choice": choice, "example": name, "iafc": mi, "abc": ma, "winner": _winner(mi, ma)})

        add(f"default ({mode}, u_max = {sc.u_max:g}, MSE 0-{T:g} s, 1 ms)", _mse(base["iafc"]), _mse(base["abc"]))
        if T > 1.0:
            add(f"MSE over 1-{T:g} s", _mse(base["iafc"], 1.0), _mse(base["abc"], 1.0))
        if T > 10.0:
            add("MSE over 0-10 s", _mse(base["iafc"], 0.0, 10.0), _mse(base["abc"], 0.0, 10.0))
        every = max(1, int(round(1e-2 / dt)))
        add(f"MSE on a {every * dt * 1e3:g} ms grid", _mse(base["iafc"], every=every),
            _mse(base["abc"], every=every))
        free = sc.replace(u_max=math.inf, du_max=math.inf)
        add("no input bound (u_max = inf)", _mse(_run(free, iafc, mode, T, dt)), _mse(_run(free, abc, mode, T, dt)))
        c1 = float(abc.c[0])
        if abc.n > 1:
            for c2 in (c1 / 5.0, 5.0 * c1):
                a2 = abc.replace(c=[c1, *([c2] * (abc.n - 1))])
                add(f"ABC c_2 = {c2:g} (default c_1 = {c1:g})", _mse(base["iafc"]), _mse(_run(sc, a2, mode, T, dt)))
        add(f"ABC rho_hat(0) = 1 (default {float(abc.rho_hat0):.3g})", _mse(base["iafc"]),
            _mse(_run(sc, abc.replace(rho_hat0=1.0), mode, T, dt)))
        if name == "example1":
            for seed in (1, 2):
                s2 = _examples.example1(seed=seed).replace(T=T)
                add(f"seed {seed} (default 0)", _mse(_run(s2, s2.controller("iafc"), mode, T, dt)), _mse(base["abc"]))
        if name == "example2":
            s2 = _examples.example2(theta_f0="uniform").replace(T=T)
            add("theta_f(0) uniform in [0, 1] (Table 2 stand-in; default 0)",
                _mse(_run(s2, s2.controller("iafc"), mode, T, dt)), _mse(base["abc"]))
        add(f"{other} mode (Ts = {dt * 1e3:g} ms)" if other == "sampled" else f"{other} mode",
            _mse(_run(sc, iafc, other, T, dt)), _mse(_run(sc, abc, other, T, dt)))
    ref = {r["example"]: r["winner"] for r in rows if r["choice"].startswith("default")}
    for r in rows:
        r["flips"] = r["winner"] is not None and r["winner"] != ref[r["example"]]
    return rows


def _sci(v: float | None) -> str:
    return "failed" if v is None else f"{v:.3e}"


#: the header of :func:`ranking_markdown` (the page's table is checked against it)
RANKING_HEADER = "| example | choice | MSE IAFC | MSE ABC | ABC / IAFC | lower | flips the ranking |"


def ranking_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The table of :func:`ranking_runs` in GitHub Markdown."""
    L = [RANKING_HEADER, "|---|---|---|---|---|---|---|"]
    for r in rows:
        q = f"{r['abc'] / r['iafc']:.3g}" if r["iafc"] and r["abc"] is not None else "-"
        L.append(f"| {r['example']} | {r['choice']} | {_sci(r['iafc'])} | {_sci(r['abc'])} | {q} | "
                 f"{r['winner'] or '-'} | {'**yes**' if r['flips'] else 'no'} |")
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
