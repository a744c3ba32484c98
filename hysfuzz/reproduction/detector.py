"""The direction detector's boundary layer, measured: reversals of u and MSE in both modes (``docs/limits.md``).

The IAFC's sgn(du/dt) comes from a play operator of half-width ``direction_band`` on the uncompensated command
and a boundary layer ``direction_width`` (:meth:`hysfuzz.Controller.direction`). :func:`detector_runs` runs
examples 1-3 in both modes for several widths (as fractions of the band), with and without the examples' input
bound, and counts the reversals of u (:func:`hysfuzz.reproduction.metrics.reversals`); :func:`meets_target`
is the rule the default width was chosen by: the sampled loop reverses u no more than twice and no less than
half as often as the continuous loop, and its MSE (34) is at most 5 % above the exact sign's.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..examples import EXAMPLES
from ..simulation import simulate
from .metrics import reversals

__all__ = ["DetectorRow", "detector_runs", "detector_markdown", "detector_conclusion", "meets_target", "references",
           "RATIOS", "COUNT_FACTOR", "MSE_RISE"]

#: width / band ratios measured by default (0: the exact sign)
RATIOS = (0.0, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0)
#: the sampled count may exceed the fewest continuous reversals by at most this factor
COUNT_FACTOR = 2.0
#: the sampled MSE may exceed the exact sign's sampled MSE by at most this fraction
MSE_RISE = 0.05


@dataclass(frozen=True)
class DetectorRow:
    """One example, one bound, one width: reversals of u per run and MSE (34), continuous and sampled."""

    example: str
    u_max: float
    ratio: float  #: direction_width / direction_band
    width: float  #: direction_width (units of u)
    reversals_continuous: int | None  #: None: the run failed
    reversals_sampled: int | None
    mse_continuous: float | None
    mse_sampled: float | None


def _run(sc, ctrl, mode: str) -> tuple[int | None, float | None]:
    r = simulate(sc, ctrl, mode=mode, raise_on_failure=False)
    if r.status != "ok":
        return None, None
    return reversals(r.u), r.mse()


def detector_runs(
    ratios: Iterable[float] = RATIOS,
    examples: Sequence[str] = ("example1", "example2", "example3"),
    bounds: Sequence[float] = (10.0, float("inf")),
    T: float | None = None,
) -> list[DetectorRow]:
    """Run the IAFC of each example for every width ratio and bound, in both modes (20 s unless ``T``).

    Parameters
    ----------
    ratios : iterable of float
        ``direction_width / direction_band`` values in [0, 1].
    examples : sequence of str
        Names in :data:`hysfuzz.examples.EXAMPLES`.
    bounds : sequence of float
        ``u_max`` values (``inf``: no bound).
    T : float, optional
        Horizon (s); default the scenario's.
    """
    rows = []
    for u_max in bounds:
        for name in examples:
            sc = EXAMPLES[name](u_max=u_max)
            if T is not None:
                sc = sc.replace(T=T)
            base = sc.controller("iafc")
            for q in ratios:
                ctrl = base.replace(direction_width=float(q) * base.direction_band)
                rc, mc = _run(sc, ctrl, "continuous")
                rs, ms = _run(sc, ctrl, "sampled")
                rows.append(DetectorRow(name, float(u_max), float(q), float(ctrl.direction_width), rc, rs, mc, ms))
    return rows


def meets_target(row: DetectorRow, exact: DetectorRow | None, fewest_continuous: int | None) -> tuple[bool, str]:
    """Whether ``row`` meets the rule of the module docstring.

    Parameters
    ----------
    row : DetectorRow
        The width judged.
    exact : DetectorRow or None
        The same example's and bound's row with the exact sign (width 0): its sampled MSE is the reference.
    fewest_continuous : int or None
        The fewest reversals of the continuous loop over the widths measured for this example and bound.

    Returns
    -------
    (ok, reason)
        A failed run never meets it.
    """
    rs = row.reversals_sampled
    if row.reversals_continuous is None or rs is None or row.mse_sampled is None:
        return False, "a run failed"
    if fewest_continuous is None:
        return False, "no continuous reference"
    if rs > COUNT_FACTOR * max(fewest_continuous, 1):
        return False, (f"sampled reversals {rs} more than {COUNT_FACTOR:g}x the continuous loop's fewest, "
                       f"{fewest_continuous}")
    if exact is None or exact.mse_sampled is None:
        return False, "no exact-sign reference"
    if row.mse_sampled > (1 + MSE_RISE) * exact.mse_sampled:
        return False, (f"sampled MSE {row.mse_sampled:.4e} more than {MSE_RISE:.0%} above the exact sign's "
                       f"{exact.mse_sampled:.4e}")
    return True, "met"


def references(rows: Sequence[DetectorRow], row: DetectorRow) -> tuple[DetectorRow | None, int | None]:
    """The exact-sign row and the fewest continuous reversals of ``row``'s example and bound in ``rows``."""
    same = [r for r in rows if r.example == row.example and r.u_max == row.u_max]
    exact = next((r for r in same if r.ratio == 0.0), None)
    counts = [r.reversals_continuous for r in same if r.reversals_continuous is not None]
    return exact, (min(counts) if counts else None)


def detector_markdown(rows: Sequence[DetectorRow]) -> str:
    """The table of ``docs/limits.md``: a row per bound and width, a cell per example."""
    examples = list(dict.fromkeys(r.example for r in rows))
    head = "| u_max | width / band (width) | " + " | ".join(
        f"{e}: reversals c / s, MSE c / s" for e in examples) + " | target |"
    lines = [head, "|---|---|" + "---|" * len(examples) + "---|"]
    keys = list(dict.fromkeys((r.u_max, r.ratio) for r in rows))
    for u_max, q in keys:
        cells, ok_all, width = [], True, 0.0
        for e in examples:
            row = next(r for r in rows if r.example == e and r.u_max == u_max and r.ratio == q)
            width = row.width
            rev = "/".join("fails" if v is None else str(v) for v in (row.reversals_continuous, row.reversals_sampled))
            mse = " / ".join("-" if v is None else f"{v:.4e}" for v in (row.mse_continuous, row.mse_sampled))
            cells.append(f"{rev}, {mse}")
            ok_all &= meets_target(row, *references(rows, row))[0]
        lines.append(f"| {u_max:g} | {q:g} ({width:g}) | " + " | ".join(cells) + f" | {'met' if ok_all else '-'} |")
    return "\n".join(lines) + "\n\n" + detector_conclusion(rows) + "\n"


def detector_conclusion(rows: Sequence[DetectorRow]) -> str:
    """One paragraph from ``rows``: which ratios meet the rule everywhere, and what the first of them does."""
    keys = list(dict.fromkeys(r.ratio for r in rows))
    ok = [q for q in keys if all(meets_target(r, *references(rows, r))[0] for r in rows if r.ratio == q)]
    if not ok:
        return "No width measured meets the rule on every example and bound."
    q = ok[0]
    chosen = [r for r in rows if r.ratio == q]
    rel = []
    for r in chosen:
        exact = references(rows, r)[0]
        if exact is not None and exact.mse_sampled and r.mse_sampled is not None:
            rel.append(100 * (r.mse_sampled / exact.mse_sampled - 1))
    pairs = ", ".join(f"{r.example} {'bounded' if np.isfinite(r.u_max) else 'unbounded'} "
                      f"{r.reversals_sampled} / {r.reversals_continuous}" for r in chosen)
    names = ", ".join(f"{x:g}" for x in ok)
    return (f"Width / band ratios that meet the rule on every example and bound: {names}. At {q:g} the sampled / "
            f"continuous reversals are {pairs}; the sampled MSE differs from the exact sign's by "
            f"{min(rel):+.1f} % to {max(rel):+.1f} %.")
