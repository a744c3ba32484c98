"""The records of a reproduction and their table, CSV and JSON forms.

:class:`RunRecord` is one closed-loop run in numbers (our MSE (34) beside the paper's), :class:`RunReport`
what :func:`~hysfuzz.reproduction.run_example` returns and :class:`ReproductionReport` what
:func:`~hysfuzz.reproduction.reproduce` returns: its Markdown table, CSV and JSON summary.
"""

from __future__ import annotations

import csv
import io
import math
import platform
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .._text import num
from ..simulation import SimulationResult

__all__ = ["RunRecord", "RunReport", "ReproductionReport", "NOT_GIVEN"]

#: what the table prints where the paper gives no number
NOT_GIVEN = "not given"


@dataclass
class RunRecord:
    """One closed-loop run in numbers.

    Attributes
    ----------
    example, controller, mode : str
        What ran.
    mse, mse_after_1s : float or None
        Our mean square tracking error (34) over 0-T and over 1 s-T (None when the run failed or T < 1 s).
    paper_mse : float or None
        The paper's MSE for this example and controller (None: not given).
    wall_s : float
        Wall-clock time of the simulation (s).
    T, dt : float
        Horizon and output grid step / sample time (s).
    status : str
        ``"ok"`` or ``"failed"`` (with ``message``).
    paper_table : str
        Where the paper's number comes from (``"Table 1"``).
    max_abs_u : float or None
        Largest |u| of the input the plant received (units of u).
    reversals : float or None
        Reversals of u per 20 s (:func:`hysfuzz.reproduction.metrics.reversals`).
    u_max : float or None
        The actuator saturation of the run (None: unbounded).
    """

    example: str
    controller: str
    mode: str
    mse: float | None
    mse_after_1s: float | None
    paper_mse: float | None
    wall_s: float
    T: float
    dt: float
    status: str = "ok"
    message: str = ""
    paper_table: str = ""
    max_abs_u: float | None = None
    reversals: float | None = None
    u_max: float | None = None

    @property
    def ratio(self) -> float | None:
        """Ours / the paper's MSE (None where either is missing)."""
        if self.mse is None or self.paper_mse is None or self.paper_mse == 0:
            return None
        return self.mse / self.paper_mse

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (adds ``ratio``)."""
        d = asdict(self)
        d["ratio"] = self.ratio
        return d


def _fmt(v: float | None, spec: str = ".4e") -> str:
    return num(v, spec, missing=NOT_GIVEN)


def _winner(values: dict[str, float | None]) -> str | None:
    known = {k: v for k, v in values.items() if v is not None and math.isfinite(v)}
    if len(known) < 2:
        return None
    return min(known, key=known.__getitem__)


@dataclass
class RunReport:
    """What :func:`run_example` returns: the result, its record, the files written and notes."""

    result: SimulationResult
    record: RunRecord
    files: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    total_s: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the record's keys (``wall_s``: the simulation) plus ``total_s`` (set-up, run and files),
        ``files``, ``notes`` and ``metrics`` (:meth:`SimulationResult.metrics`, None for a failed run)."""
        d = self.record.to_dict()
        d["total_s"] = self.total_s
        d["files"] = {k: str(v) for k, v in self.files.items()}
        d["notes"] = list(self.notes)
        d["metrics"] = self.result.metrics() if self.result.status == "ok" and self.result.t.size > 1 else None
        return d


@dataclass
class ReproductionReport:
    """What :func:`reproduce` returns.

    Attributes
    ----------
    records : list of RunRecord
        One per (example, controller), in order.
    mode : str
        Simulation mode of every run.
    T : float
        Horizon (s).
    results : dict
        ``{(example, controller): SimulationResult}``.
    paper : dict
        ``{example: scenario.paper}``: the paper's tables, figures and MSEs.
    figures : dict of str to Path
        Figure files by name (empty when nothing was written).
    files : dict of str to Path
        Every file written, by name (``table_md``, ``table_csv``, ``summary``, and the figures).
    wall_s : float
        Wall-clock time of the whole reproduction (s).
    """

    records: list[RunRecord]
    mode: str
    T: float
    results: dict[tuple[str, str], SimulationResult] = field(default_factory=dict, repr=False)
    paper: dict[str, dict[str, Any]] = field(default_factory=dict)
    figures: dict[str, Path] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)
    wall_s: float = float("nan")
    #: the same runs without the input bound (u_max = du_max = inf), when the bounded runs had one
    unbounded: ReproductionReport | None = None

    @property
    def examples(self) -> list[str]:
        """The examples, in run order."""
        return list(dict.fromkeys(r.example for r in self.records))

    def winners(self) -> dict[str, dict[str, str | None]]:
        """Per example: the controller with the lower MSE in our runs and in the paper (None: no comparison).

        ``ours`` compares the controllers that ran; ``paper`` compares the controllers the paper gives MSEs
        for (Table 1, 4; Table 5 gives none).
        """
        out: dict[str, dict[str, str | None]] = {}
        for ex in self.examples:
            ours = {r.controller: r.mse for r in self.records if r.example == ex}
            paper = dict(self.paper.get(ex, {}).get("mse", {}))
            out[ex] = {"ours": _winner(ours), "paper": _winner(paper)}
        return out

    def table_rows(self) -> list[dict[str, str]]:
        """The comparison table as rows of strings (the columns of :meth:`markdown` and :meth:`csv`)."""
        win = self.winners()
        rows = []
        for r in self.records:
            table = self.paper.get(r.example, {}).get("table", "")
            w = win[r.example]
            rows.append({
                "example": r.example,
                "controller": r.controller,
                f"MSE 0-{self.T:g} s": _fmt(r.mse) if r.status == "ok" else f"failed{_failed_at(r.message)}",
                f"MSE 1-{self.T:g} s": _fmt(r.mse_after_1s) if r.mse_after_1s is not None else "-",
                "paper MSE": _fmt(r.paper_mse),
                "paper table": table.split(" (")[0],
                "ours / paper": _fmt(r.ratio, ".3g"),
                "winner (ours)": w["ours"] or "-",
                "winner (paper)": w["paper"] or NOT_GIVEN,
            })
        return rows

    def markdown(self) -> str:
        """The table in GitHub Markdown."""
        rows = self.table_rows()
        cols = list(rows[0]) if rows else []
        lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
        lines += ["| " + " | ".join(row[c] for c in cols) + " |" for row in rows]
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        """The table as CSV, with numbers in full precision (``mse``, ``mse_after_1s``, ``paper_mse``, ...)."""
        buf = io.StringIO()
        win = self.winners()
        cols = ["example", "controller", "mode", "T", "mse", "mse_after_1s", "paper_mse", "paper_table", "ratio",
                "winner_ours", "winner_paper", "wall_s", "status"]
        wr = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
        wr.writeheader()
        for r in self.records:
            wr.writerow({
                "example": r.example, "controller": r.controller, "mode": r.mode, "T": r.T,
                "mse": _csv_num(r.mse), "mse_after_1s": _csv_num(r.mse_after_1s),
                "paper_mse": _csv_num(r.paper_mse, NOT_GIVEN),
                "paper_table": self.paper.get(r.example, {}).get("table", "").split(" (")[0],
                "ratio": _csv_num(r.ratio, NOT_GIVEN), "winner_ours": win[r.example]["ours"] or "",
                "winner_paper": win[r.example]["paper"] or NOT_GIVEN, "wall_s": f"{r.wall_s:.3f}",
                "status": r.status,
            })
        return buf.getvalue()

    def to_dict(self) -> dict[str, Any]:
        """The JSON summary: mode, T, one record per run, winners, files, wall time, platform."""
        return {
            "mode": self.mode, "T": _finite(self.T),
            "records": [r.to_dict() for r in self.records],
            "winners": self.winners(),
            "files": {k: str(v) for k, v in self.files.items()},
            "wall_s": _finite(self.wall_s),
            "unbounded": None if self.unbounded is None else {
                "records": [r.to_dict() for r in self.unbounded.records], "winners": self.unbounded.winners()},
            "platform": {"python": platform.python_version(), "machine": platform.machine(),
                         "processor": platform.processor() or platform.machine()},
        }


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _csv_num(v: float | None, missing: str = "") -> str:
    return missing if v is None else repr(float(v))


def _failed_at(message: str) -> str:
    """' at t = 0.005 s (diverged)' from a SimulationError message, for the table."""
    import re

    m = re.search(r"at t = ([0-9.eE+-]+) s", message or "")
    why = "diverged" if "non-finite or exceeded" in (message or "") else (
        "g-hat reached 0" if "g-hat" in (message or "") else "integrator" if "integrator" in (message or "") else "")
    return (f" at t = {m.group(1)} s" if m else "") + (f" ({why})" if why else "")
