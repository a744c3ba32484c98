"""Output feedback, measured (``docs/output-feedback.md``): full state against the output y with each observer.

:func:`feedback_runs` runs examples 1 and 2 with the IAFC and the ABC in the sampled mode (1 kHz, 0-20 s), with
the whole state and with y only through each observer at its default (:meth:`hysfuzz.Scenario.output_feedback`),
over a grid of sensor noise, quantization and delay; :func:`eps_runs` varies the high-gain observer's eps against
the noise (the design rule); :func:`kalman_runs` the Kalman observer's process noise q on example 1's IAFC with
the goal's sensor (:func:`kalman_claims` its sentence). Each row keeps the MSE (34) over 1-20 s, the RMS
estimation error of each state and the reversals of u (:func:`hysfuzz.reproduction.metrics.reversals`, the noise
reaching the actuator); a run that fails keeps the time it failed at. :func:`feedback_markdown` formats rows;
:func:`parse_markdown` reads them back from the page, so that the page's claims (:func:`claims`) are recomputed
from its own table in the tests.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ..examples import EXAMPLES
from ..simulation import simulate
from .metrics import reversals

__all__ = ["FeedbackRow", "feedback_runs", "eps_runs", "feedback_markdown", "parse_markdown", "claims",
           "run_row", "NOISES", "QUANTA", "DELAYS", "OBSERVERS", "EPS_GRID", "KALMAN_Q", "KALMAN_SENSOR", "kalman_runs",
           "kalman_claims"]

NOISES = (0.0, 1e-4, 1e-3)
QUANTA = (0.0, 1e-4, 1e-3)
DELAYS = (0, 1)
OBSERVERS = ("high-gain", "luenberger", "levant")
#: the high-gain observer's eps (s) against the noise, for the design rule
EPS_GRID = (0.001, 0.002, 0.005, 0.01)
#: the Kalman observer's process noise q (its tuning knob) on example 1's IAFC with the sensor KALMAN_SENSOR
KALMAN_Q = (1e-6, 1e-5, 1e-4, 1e-3)
KALMAN_SENSOR = (1e-4, 1e-4, 1)  # noise std, quantum, delay: the goal's sensor (#24)
T_END = 20.0
AFTER = 1.0


@dataclass(frozen=True)
class FeedbackRow:
    """One run: ``observer`` is ``"full state"`` for the state-feedback reference."""

    example: str
    controller: str
    observer: str
    eps: float | None
    noise: float
    quantum: float
    delay: int
    failed_at: float | None  #: time of the failure (s), None for a run that finished
    mse: float | None  #: MSE (34) over 1-20 s
    rms: tuple[float, ...] | None  #: RMS estimation error of each state
    reversals: int | None
    kalman_q: float | None = None  #: the Kalman observer's process noise (None for the others)


def run_row(example: str, controller: str, observer: str, noise: float = 0.0, quantum: float = 0.0,
            delay: int = 0, eps: float | None = None, T: float = T_END, kalman_q: float | None = None) -> FeedbackRow:
    """One run of the table (module docstring)."""
    sc = EXAMPLES[example]()
    if observer != "full state":
        sc = sc.output_feedback(noise=noise, quantum=quantum, delay=delay, observer=observer, observer_eps=eps,
                                kalman_q=kalman_q)
    r = simulate(sc, controller, mode="sampled", T=T, raise_on_failure=False)
    failed = None if r.status == "ok" else float(r.t[-1])
    ok = failed is None
    return FeedbackRow(example, controller, observer, eps, noise, quantum, delay, failed,
                       r.mse(after=AFTER) if ok else None,
                       None if (not ok or r.estimation_rms is None) else tuple(r.estimation_rms),
                       reversals(r.u) if ok else None, kalman_q)


def feedback_runs(examples: Sequence[str] = ("example1", "example2"), controllers: Sequence[str] = ("iafc", "abc"),
                  observers: Sequence[str] = OBSERVERS, noises: Sequence[float] = NOISES,
                  quanta: Sequence[float] = QUANTA, delays: Sequence[int] = DELAYS) -> list[FeedbackRow]:
    """The main table: for each example and controller, the full state and every observer x sensor setting."""
    rows = []
    for ex, ctrl in itertools.product(examples, controllers):
        rows.append(run_row(ex, ctrl, "full state"))
        for ob, nz, q, d in itertools.product(observers, noises, quanta, delays):
            rows.append(run_row(ex, ctrl, ob, nz, q, d))
    return rows


def eps_runs(examples: Sequence[str] = ("example1", "example2"), eps_grid: Sequence[float] = EPS_GRID,
             noises: Sequence[float] = NOISES) -> list[FeedbackRow]:
    """The IAFC with the high-gain observer: eps against the noise (no quantization, no delay)."""
    return [run_row(ex, "iafc", "high-gain", nz, 0.0, 0, eps)
            for ex, eps, nz in itertools.product(examples, eps_grid, noises)]


_HEAD = ("| example | controller | observer | eps (s) | noise std | quantum | delay | MSE (1-20 s) "
         "| RMS error x1, x2 | reversals of u |")


def _g(v: float | None, fmt: str = ".3g") -> str:
    return "-" if v is None else format(v, fmt)


def feedback_markdown(rows: Iterable[FeedbackRow]) -> str:
    """The rows as a Markdown table (a failed run: "fails at t = ..." in the MSE column)."""
    lines = [_HEAD, "|" + "---|" * 10]
    for r in rows:
        mse = f"fails at t = {r.failed_at:.3g} s" if r.failed_at is not None else f"{r.mse:.3e}"
        rms = "-" if r.rms is None else ", ".join(f"{v:.2e}" for v in r.rms)
        ob = r.observer if r.kalman_q is None else f"kalman (q = {r.kalman_q:g})"
        lines.append(f"| {r.example} | {r.controller.upper()} | {ob} | {_g(r.eps)} | {r.noise:g} "
                     f"| {r.quantum:g} | {r.delay} | {mse} | {rms} | {_g(r.reversals, 'd')} |")
    return "\n".join(lines) + "\n"


def parse_markdown(text: str) -> list[FeedbackRow]:
    """The rows of a table written by :func:`feedback_markdown` (its numbers as printed)."""
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 10 or cells[0] in ("example", "---") or set(cells[0]) <= {"-"}:
            continue
        ex, ctrl, ob, eps, nz, q, d, mse, rms, rev = cells
        m = re.match(r"fails at t = ([0-9.e+-]+) s", mse)
        k = re.fullmatch(r"kalman \(q = ([0-9.e+-]+)\)", ob)
        rows.append(FeedbackRow(ex, ctrl.lower(), ob, None if eps == "-" else float(eps), float(nz), float(q),
                                int(d), float(m.group(1)) if m else None, None if m else float(mse),
                                None if rms == "-" else tuple(float(v) for v in rms.split(",")),
                                None if rev == "-" else int(rev), float(k.group(1)) if k else None))
        if k:
            rows[-1] = dataclasses.replace(rows[-1], observer="kalman")
    return rows


def _full(rows: Sequence[FeedbackRow], ex: str, ctrl: str) -> FeedbackRow:
    return next(r for r in rows if r.example == ex and r.controller == ctrl and r.observer == "full state")


def claims(rows: Sequence[FeedbackRow], eps_rows: Sequence[FeedbackRow]) -> list[str]:
    """The page's statements, each computed from the tables' rows as printed (:func:`parse_markdown`), so the tests
    recompute them from the page."""
    out = []
    obs = [r for r in rows if r.observer != "full state"]
    pairs = sorted({(r.example, r.controller) for r in rows})
    # 1. the ideal sensor: how close each observer comes to the full state
    for ex, ctrl in pairs:
        f = _full(rows, ex, ctrl)
        parts = []
        for ob in OBSERVERS:
            r = next((r for r in obs if (r.example, r.controller, r.observer, r.noise, r.quantum, r.delay)
                      == (ex, ctrl, ob, 0.0, 0.0, 0)), None)
            if r is None:
                continue
            if r.failed_at is not None:
                parts.append(f"{ob} fails (t = {r.failed_at:.3g} s)")
            else:
                parts.append(f"{ob} {r.mse / f.mse:.3g}x its MSE and {r.reversals / max(f.reversals, 1):.3g}x its "
                             "reversals")
        out.append(f"{ex}, {ctrl.upper()}, ideal sensor, against the full state: " + "; ".join(parts) + ".")
    # 2. noise reaching the actuator: reversals with a noisy or quantized sensor
    for ex, ctrl in pairs:
        f = _full(rows, ex, ctrl)
        rev = [r.reversals for r in obs if r.example == ex and r.controller == ctrl and r.failed_at is None
               and (r.noise > 0 or r.quantum > 0)]
        if rev:
            out.append(f"{ex}, {ctrl.upper()}: with noise or quantization u reverses {min(rev)} to {max(rev)} times "
                       f"in 20 s ({f.reversals} with the full state).")
    # 3. failures, by controller and noise
    for ctrl in sorted({r.controller for r in obs}):
        parts = []
        for nz in sorted({r.noise for r in obs}):
            sel = [r for r in obs if r.controller == ctrl and r.noise == nz]
            parts.append(f"{sum(r.failed_at is not None for r in sel)} of {len(sel)} at noise {nz:g}")
        out.append(f"{ctrl.upper()} runs that fail: " + ", ".join(parts) + ".")
    lev = [r for r in obs if r.observer == "levant"]
    if lev:
        out.append(f"Levant's differentiator fails in {sum(r.failed_at is not None for r in lev)} of {len(lev)} runs.")
    # 4. the design rule from the eps table
    exs = sorted({r.example for r in eps_rows})
    for ex in exs:
        parts = []
        for nz in sorted({r.noise for r in eps_rows}):
            sel = [r for r in eps_rows if r.example == ex and r.noise == nz]
            ok = [r for r in sel if r.failed_at is None]
            if not ok:
                parts.append(f"noise {nz:g}: none finishes")
                continue
            best = min(ok, key=lambda r: r.mse)
            parts.append(f"noise {nz:g}: eps in {{{', '.join(f'{r.eps:g}' for r in ok)}}} s finish, the best MSE "
                         f"{best.mse:.3g} at {best.eps:g} s, u reverses {min(r.reversals for r in ok)} to "
                         f"{max(r.reversals for r in ok)} times")
        out.append(f"{ex}, IAFC, high-gain observer: " + "; ".join(parts) + ".")
    noises = sorted({r.noise for r in eps_rows})
    dead = [nz for nz in noises if all(r.failed_at is not None for r in eps_rows if r.noise == nz)]
    largest = {ex: max((r.eps for r in eps_rows if r.example == ex and r.noise == 0.0 and r.failed_at is None),
                       default=None) for ex in exs}
    def fewer_with_larger_eps(ex: str, nz: float) -> bool:
        rev = [r.reversals for r in sorted(eps_rows, key=lambda r: r.eps)
               if r.example == ex and r.noise == nz and r.failed_at is None]
        return len(rev) >= 2 and all(a > b for a, b in zip(rev, rev[1:], strict=False))

    noisy = [nz for nz in noises if nz > 0 and nz not in dead]
    mono = bool(noisy) and all(fewer_with_larger_eps(ex, nz) for ex in exs for nz in noisy)
    if dead and all(v is not None for v in largest.values()):
        lim = ", ".join(f"{v:g} s ({ex})" for ex, v in largest.items())
        more = (f"with noise ({', '.join(f'{nz:g}' for nz in noisy)}) every smaller eps reverses u more often"
                if mono else "the reversals do not fall monotonically with eps")
        out.append(f"Design rule: eps has an upper bound set by the plant's fastest transient, not by the noise (the "
                   f"largest eps that finishes without noise: {lim}); {more}; from noise std {min(dead):g} on no eps "
                   "of the grid keeps the IAFC running. So choose eps just below that bound (the least noise on u "
                   "that still follows the transient), and keep the noise below the level where the adaptive laws "
                   "break down, or filter u.")
    return out


def claims_markdown(rows: Sequence[FeedbackRow], eps_rows: Sequence[FeedbackRow]) -> str:
    """:func:`claims` as a Markdown list."""
    return "\n".join(f"- {c}" for c in claims(rows, eps_rows)) + "\n"



def kalman_runs(q_grid: Sequence[float] = KALMAN_Q) -> list[FeedbackRow]:
    """Example 1, IAFC, the sensor :data:`KALMAN_SENSOR`: the full state, the Luenberger observer (default poles)
    and the Kalman observer for each process noise q of ``q_grid``."""
    nz, qy, d = KALMAN_SENSOR
    return ([run_row("example1", "iafc", "full state"), run_row("example1", "iafc", "luenberger", nz, qy, d)]
            + [run_row("example1", "iafc", "kalman", nz, qy, d, kalman_q=q) for q in q_grid])


def kalman_claims(rows: Sequence[FeedbackRow]) -> str:
    """The Kalman sub-table's sentence, computed from its rows as printed (a Markdown list item)."""
    f = _full(rows, "example1", "iafc")
    lu = next(r for r in rows if r.observer == "luenberger")
    ks = [r for r in rows if r.observer == "kalman"]
    ok = [r for r in ks if r.failed_at is None]
    fails = [f"{r.kalman_q:g}" for r in ks if r.failed_at is not None]
    if not ok:
        return "- example1, IAFC: the Kalman observer fails for every q of the grid.\n"
    best = min(ok, key=lambda r: r.mse)
    lu_txt = (f"fails at t = {lu.failed_at:.3g} s" if lu.failed_at is not None else
              f"{lu.mse / f.mse:.3g}x and {lu.reversals} reversals")
    return (f"- example1, IAFC, noise {KALMAN_SENSOR[0]:g}, quantum {KALMAN_SENSOR[1]:g}, delay {KALMAN_SENSOR[2]}: "
            f"the Kalman observer's MSE after 1 s is {min(r.mse for r in ok) / f.mse:.3g}x to "
            f"{max(r.mse for r in ok) / f.mse:.3g}x the full state's over q in "
            f"{{{', '.join(f'{r.kalman_q:g}' for r in ok)}}}"
            + (f" (q = {', '.join(fails)} fails)" if fails else "")
            + f"; the best, q = {best.kalman_q:g}, {best.mse / f.mse:.3g}x with {best.reversals} reversals of u "
            f"(full state {f.reversals}; the Luenberger observer's default poles: {lu_txt}).\n")
