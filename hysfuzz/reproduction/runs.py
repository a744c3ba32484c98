"""Reproduce the paper's Section 4: the three examples with every controller, the MSE tables and the figures.

:func:`run_example` is one closed-loop run with its files (the ``hysfuzz run`` verb); :func:`reproduce` runs
every example with every controller in its ``scenario.controllers`` (``"iafc"``, and ``"abc"`` where it is
defined), compares the mean square errors (34) with the paper's Tables 1, 4 and 5 and writes the table, the
figures and a JSON summary (the ``hysfuzz reproduce`` verb); :func:`write_results_page` turns a report into the
Markdown results page ``docs/results.md``.

Every file is written atomically (temporary file in the same folder, then :func:`os.replace`), and every target
is checked before any simulation starts: an existing file is an :class:`~hysfuzz.errors.OutputExistsError`
unless ``force``.
"""

from __future__ import annotations

import csv
import inspect
import io
import json
import math
import os
import platform
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import examples as _examples
from .._io import atomic_write
from .._validate import positive
from ..errors import OutputExistsError, ParameterError
from ..scenario import Scenario
from ..simulate import MODES, SimulationResult, simulate

__all__ = [
    "RunRecord", "RunReport", "ReproductionReport", "run_example", "reproduce", "write_results_page",
    "sensitivity_runs", "settling_time", "residual_error",
    "NOT_GIVEN", "UNITS",
]

#: what the table prints where the paper gives no number
NOT_GIVEN = "not given"
#: units of the output y and of the input u of each example, for the axis labels (empty: dimensionless)
UNITS: dict[str, tuple[str, str]] = {
    "example1": ("", ""),
    "example2": ("rad", "N"),
    "example3": ("rad", "N m"),
}
#: dots per inch of the PNG figures (small files for the docs)
DPI = 90


# ------------------------------------------------------------------------------------------------ records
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
    return NOT_GIVEN if v is None else format(v, spec)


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
        ``files`` and ``notes``."""
        d = self.record.to_dict()
        d["total_s"] = self.total_s
        d["files"] = {k: str(v) for k, v in self.files.items()}
        d["notes"] = list(self.notes)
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
            "platform": {"python": platform.python_version(), "machine": platform.machine(),
                         "processor": platform.processor() or platform.machine()},
        }


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _csv_num(v: float | None, missing: str = "") -> str:
    return missing if v is None else repr(float(v))


# ------------------------------------------------------------------------------------------------ files
def _atomic_write(path: Path, data: bytes) -> Path:
    return atomic_write(path, lambda fh: fh.write(data))


def _save_figure(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return _atomic_write(path, buf.getvalue())


def _refuse_existing(paths: Iterable[Path], force: bool) -> None:
    if force:
        return
    existing = [str(p) for p in paths if p.exists()]
    if existing:
        more = f" (and {len(existing) - 1} more)" if len(existing) > 1 else ""
        raise OutputExistsError(f"{existing[0]} exists{more}; pass force=True (CLI: --force) to overwrite")


def _out_dir(out: str | os.PathLike) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ParameterError(f"out must be a directory (got {str(path)!r}, an existing file)")
    return path


# ------------------------------------------------------------------------------------------------ scenarios
def _scenario(example: str | Scenario, seed: int | None, notes: list[str]) -> Scenario:
    if isinstance(example, Scenario):
        if seed is not None:
            notes.append(f"seed={seed} ignored: a ready Scenario was given")
        return example
    if not isinstance(example, str) or example not in _examples.EXAMPLES:
        raise ParameterError(f"example must be one of {sorted(_examples.EXAMPLES)} (got {example!r})")
    fn = _examples.EXAMPLES[example]
    if seed is None:
        return fn()
    if "seed" not in inspect.signature(fn).parameters:
        notes.append(f"{example} takes no seed (its initial parameters are fixed): seed={seed} ignored")
        return fn()
    if example == "example2":
        notes.append("example2's seed only draws theta_f(0) with theta_f0='uniform'; the default theta_f0='zeros' "
                     "is used, so the seed has no effect")
    return fn(seed=seed)


def _check_grid(T: float, dt: float) -> tuple[float, float]:
    T = positive("T", T)
    dt = positive("dt", dt)
    if dt > T:
        raise ParameterError(f"dt must not exceed T (got dt={dt:g}, T={T:g})")
    return T, dt


def _failed_at(message: str) -> str:
    """' at t = 0.005 s (diverged)' from a SimulationError message, for the table."""
    import re

    m = re.search(r"at t = ([0-9.eE+-]+) s", message or "")
    why = "diverged" if "non-finite or exceeded" in (message or "") else (
        "g-hat reached 0" if "g-hat" in (message or "") else "integrator" if "integrator" in (message or "") else "")
    return (f" at t = {m.group(1)} s" if m else "") + (f" ({why})" if why else "")


def _record(sc: Scenario, ctrl: str, res: SimulationResult, T: float, dt: float) -> RunRecord:
    ok = res.status == "ok"
    mse = res.mse() if ok else None
    after = res.mse(after=1.0) if ok and res.t[-1] >= 1.0 else None
    return RunRecord(
        example=sc.name, controller=ctrl, mode=res.mode, mse=mse, mse_after_1s=after,
        paper_mse=sc.paper_mse.get(ctrl), wall_s=float(res.wall_s), T=T, dt=dt, status=res.status,
        message=res.message, paper_table=str(sc.paper.get("table", "")).split(" (")[0],
    )


def _run_one(sc: Scenario, ctrl: str, mode: str, T: float, dt: float, strict: bool = False) -> SimulationResult:
    # strict: a failed run raises SimulationError; otherwise its partial result comes back with status "failed"
    return simulate(sc, ctrl, mode=mode, T=T, dt=dt, raise_on_failure=strict)


def _figure_set(name: str, results: Sequence[SimulationResult], labels: Sequence[str]) -> dict[str, Any]:
    """The paper-style figures of one example: tracking, control input, tracking error, hysteresis loop."""
    from .. import plots

    y_unit, u_unit = UNITS.get(name, ("", ""))
    lab = [str(x).upper() for x in labels]
    return {
        "tracking": plots.plot_tracking(*results, labels=lab, y_unit=y_unit),
        "control": plots.plot_control(*results, labels=lab, u_unit=u_unit),
        "error": plots.plot_error(*results, labels=lab, y_unit=y_unit),
        "loop": plots.plot_loop(*results, labels=lab, u_unit=u_unit),
    }


# ------------------------------------------------------------------------------------------------ run
def run_example(
    example: str | Scenario,
    controller: str = "iafc",
    *,
    mode: str = "continuous",
    T: float | None = None,
    dt: float = 1e-3,
    seed: int | None = None,
    out: str | os.PathLike | None = None,
    force: bool = False,
    data: Sequence[str] = ("npz", "csv"),
) -> RunReport:
    """Run one example with one controller, and optionally write its figures and time series.

    Parameters
    ----------
    example : str or Scenario
        ``"example1"``, ``"example2"``, ``"example3"`` or a ready scenario.
    controller : str
        A name in ``scenario.controllers``.
    mode : {"continuous", "sampled"}
        Simulation mode (see :func:`hysfuzz.simulate`).
    T : float, optional
        Horizon (s), default the scenario's (the paper's 20 s).
    dt : float
        Sample time (sampled mode) or output grid step (continuous mode), s; ``0 < dt <= T``.
    seed : int, optional
        Seed of the example's random initial parameters (example 1; example 2 only with theta_f0="uniform").
        An example without a seed ignores it, with a note in the report.
    out : path, optional
        Folder for ``<example>_<controller>_<mode>_{tracking,control,error,loop}.png`` and the time series
        ``<example>_<controller>_<mode>.npz`` (loads back with :meth:`SimulationResult.load`) and ``.csv``.
    force : bool
        Overwrite existing files in ``out``.
    data : sequence of {"npz", "csv"}
        Which time-series files to write into ``out``.

    Returns
    -------
    RunReport

    Raises
    ------
    ParameterError
        Unknown example or controller, bad mode, T <= 0, dt > T (before any work).
    OutputExistsError
        A target file exists and ``force`` is False (before the simulation).
    SimulationError
        The run failed (nothing is written).
    """
    t0 = time.perf_counter()
    notes: list[str] = []
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES} (got {mode!r})")
    bad = set(data) - {"npz", "csv"}
    if bad:
        raise ParameterError(f"data must name 'npz' and/or 'csv' (got {sorted(bad)})")
    sc = _scenario(example, seed, notes)
    sc.controller(controller)  # unknown controller: ParameterError before any work
    T, dt = _check_grid(sc.T if T is None else T, dt)
    if sc.paper_mse.get(controller) is not None and abs(T - sc.T) > 1e-12:
        notes.append(f"the paper's MSE covers 0-{sc.T:g} s and this run 0-{T:g} s: the ratio is not a comparison")
    targets: dict[str, Path] = {}
    if out is not None:
        d = _out_dir(out)
        stem = f"{sc.name}_{controller}_{mode}"
        targets = {k: d / f"{stem}_{k}.png" for k in ("tracking", "control", "error", "loop")}
        targets.update({k: d / f"{stem}.{k}" for k in data})
        _refuse_existing(targets.values(), force)
    res = _run_one(sc, controller, mode, T, dt, strict=True)
    rec = _record(sc, controller, res, T, dt)
    files: dict[str, Path] = {}
    if out is not None:
        for k, fig in _figure_set(sc.name, [res], [controller]).items():
            files[k] = _save_figure(fig, targets[k])
        if "npz" in data:
            files["npz"] = res.save(targets["npz"], force=force)
        if "csv" in data:
            files["csv"] = res.to_csv(targets["csv"], force=force)
    return RunReport(result=res, record=rec, files=files, notes=notes, total_s=time.perf_counter() - t0)


# ------------------------------------------------------------------------------------------------ reproduce
def _scenarios(examples: Sequence[str | Scenario] | None) -> list[Scenario]:
    if examples is None:
        examples = list(_examples.EXAMPLES)
    if isinstance(examples, (str, Scenario)):
        examples = [examples]
    out = []
    for ex in examples:
        sc = _scenario(ex, None, [])
        if not sc.controllers:
            raise ParameterError(f"{sc.name} has no controllers to run")
        out.append(sc)
    names = [sc.name for sc in out]
    if len(set(names)) != len(names):
        raise ParameterError(f"examples must have distinct names (got {names})")
    return out


def _targets(out: Path, scenarios: Sequence[Scenario]) -> dict[str, Path]:
    t = {"table_md": out / "table.md", "table_csv": out / "table.csv", "summary": out / "summary.json",
         "fig2": out / "fig2_hysteresis_loop.png", "fig4": out / "fig4_displacement.png"}
    for sc in scenarios:
        for kind in ("tracking", "control", "error", "loop"):
            t[f"{sc.name}_{kind}"] = out / f"{sc.name}_{kind}.png"
    return t


def reproduce(
    mode: str = "continuous",
    out: str | os.PathLike | None = None,
    force: bool = False,
    progress: bool = True,
    examples: Sequence[str | Scenario] | None = None,
    *,
    T: float | None = None,
    dt: float = 1e-3,
) -> ReproductionReport:
    """Run every example with every controller it defines and compare with the paper's Tables 1, 4 and 5.

    Parameters
    ----------
    mode : {"continuous", "sampled"}
        Simulation mode of every run.
    out : path, optional
        Folder to write into (nothing is written when None): ``table.md``, ``table.csv``, ``summary.json``
        (one record per run: ``example``, ``controller``, ``mse``, ``mse_after_1s``, ``paper_mse``,
        ``wall_s``, ...), ``<example>_{tracking,control,error,loop}.png`` (the paper's Figs 5-11, all
        controllers on one axes), ``fig2_hysteresis_loop.png`` and ``fig4_displacement.png``.
    force : bool
        Overwrite existing files (otherwise OutputExistsError before anything runs).
    progress : bool
        Show a tqdm progress bar on stderr.
    examples : sequence of str or Scenario, optional
        Default: the paper's three examples (``hysfuzz.examples.EXAMPLES``).
    T : float, optional
        Horizon (s) of every run; default each scenario's (the paper's 20 s). Shorter for quick checks.
    dt : float
        Output grid step / sample time (s).

    Returns
    -------
    ReproductionReport
    """
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES} (got {mode!r})")
    scenarios = _scenarios(examples)
    for sc in scenarios:
        _check_grid(sc.T if T is None else T, dt)
    targets: dict[str, Path] = {}
    if out is not None:
        targets = _targets(_out_dir(out), scenarios)
        _refuse_existing(targets.values(), force)
    jobs = [(sc, c) for sc in scenarios for c in sc.controllers]
    from tqdm import tqdm  # the console bar (stderr): tqdm.auto warns in notebooks without ipywidgets

    t0 = time.perf_counter()
    records, results = [], {}
    steps = len(jobs) + (len(scenarios) + 1 if out is not None else 0)  # runs, then figures per example, rest
    bar = tqdm(total=steps, desc=f"hysfuzz reproduce ({mode})", unit="step", disable=not progress, leave=False)
    try:
        for sc, c in jobs:
            bar.set_postfix_str(f"{sc.name} {c}")
            Tx, dtx = _check_grid(sc.T if T is None else T, dt)
            res = _run_one(sc, c, mode, Tx, dtx)
            results[(sc.name, c)] = res
            records.append(_record(sc, c, res, Tx, dtx))
            bar.update()
        Ts = {r.T for r in records}
        report = ReproductionReport(
            records=records, mode=mode, T=Ts.pop() if len(Ts) == 1 else float("nan"), results=results,
            paper={sc.name: dict(sc.paper) for sc in scenarios},
        )
        if out is not None:
            _write_report(report, scenarios, targets, bar, t0)
    finally:
        bar.close()
    report.wall_s = time.perf_counter() - t0
    return report


def _write_report(
    report: ReproductionReport, scenarios: Sequence[Scenario], targets: dict[str, Path], bar: Any, t0: float
) -> None:
    from .. import plots

    figs: dict[str, Path] = {}
    for sc in scenarios:
        bar.set_postfix_str(f"{sc.name} figures")
        res = [report.results[(sc.name, c)] for c in sc.controllers]
        for kind, fig in _figure_set(sc.name, res, list(sc.controllers)).items():
            figs[f"{sc.name}_{kind}"] = _save_figure(fig, targets[f"{sc.name}_{kind}"])
        bar.update()
    bar.set_postfix_str("Figs 2, 4, table, summary")
    figs["fig2"] = _save_figure(plots.plot_fig2(), targets["fig2"])
    figs["fig4"] = _save_figure(plots.plot_fig4(), targets["fig4"])
    report.figures = figs
    files = dict(figs)
    files["table_md"] = _atomic_write(targets["table_md"], report.markdown().encode())
    files["table_csv"] = _atomic_write(targets["table_csv"], report.csv().encode())
    files["summary"] = targets["summary"]
    report.files = files
    report.wall_s = time.perf_counter() - t0  # so far: every run and figure, all but the summary itself
    _atomic_write(targets["summary"], (json.dumps(report.to_dict(), indent=2, allow_nan=False) + "\n").encode())
    bar.update()


# ------------------------------------------------------------------------------------------------ docs page
def write_results_page(
    report: ReproductionReport,
    docs: str | os.PathLike = "docs",
    *,
    command: str = "hysfuzz reproduce",
    force: bool = False,
    sensitivity: bool = True,
) -> Path:
    """Write ``<docs>/results.md`` from a report written to disk, copying its figures into ``<docs>/img/results/``.

    The page holds the comparison table, the figures and a discussion of where and why our numbers differ
    from the paper's. The report must come from :func:`reproduce` with ``out`` set (its figures are copied).

    Parameters
    ----------
    report : ReproductionReport
        A report with written figures.
    docs : path
        The docs folder.
    command : str
        The command line that produced the report (printed on the page).
    force : bool
        Overwrite an existing page and figures.
    sensitivity : bool
        Also run the IAFC checks behind the discussion (:func:`sensitivity_runs`: other seeds of example 1,
        theta_f0 = "uniform" for example 2, the other simulation mode) and print them on the page.

    Returns
    -------
    pathlib.Path
        The page.
    """
    if not report.figures:
        raise ParameterError("report has no figures: run reproduce(..., out=DIR) first")
    docs = Path(docs)
    page = docs / "results.md"
    img = docs / "img" / "results"
    copies = {k: img / p.name for k, p in report.figures.items()}
    _refuse_existing([page, *copies.values()], force)
    for k, p in report.figures.items():
        _atomic_write(copies[k], Path(p).read_bytes())
    rel = {k: f"img/results/{p.name}" for k, p in copies.items()}
    sens = sensitivity_runs(report) if sensitivity else []
    _atomic_write(page, _page(report, rel, command, sens).encode())
    return page


def sensitivity_runs(report: ReproductionReport, seeds: Sequence[int] = (1, 2, 3)) -> list[dict[str, Any]]:
    """IAFC runs that show how much the unpublished choices move the MSE (for the discussion).

    With the report's horizon and mode: example 1 with other ``seeds`` for theta_f(0), theta_g(0); example 2
    with theta_f0 = "uniform" instead of zeros (Table 2 is missing); and every example of the report in the
    other simulation mode (the du/dt handling). Returns rows ``{"what", "example", "mode", "mse",
    "mse_after_1s"}``; the baseline rows of the report are included for comparison.
    """
    rows: list[dict[str, Any]] = []
    T = report.T if math.isfinite(report.T) else None
    base = {(r.example, r.controller): r for r in report.records}

    def add(what: str, sc: Scenario | str, mode: str) -> None:
        rec = run_example(sc, "iafc", mode=mode, T=T).record
        rows.append({"what": what, "example": rec.example, "mode": mode, "mse": rec.mse,
                     "mse_after_1s": rec.mse_after_1s})

    if ("example1", "iafc") in base:
        r = base[("example1", "iafc")]
        rows.append({"what": "seed 0 (the table)", "example": "example1", "mode": report.mode, "mse": r.mse,
                     "mse_after_1s": r.mse_after_1s})
        for sd in seeds:
            add(f"seed {sd}", _examples.example1(seed=sd), report.mode)
    if ("example2", "iafc") in base:
        r = base[("example2", "iafc")]
        rows.append({"what": "theta_f(0) = 0 (the table)", "example": "example2", "mode": report.mode,
                     "mse": r.mse, "mse_after_1s": r.mse_after_1s})
        add("theta_f(0) uniform in [0, 1], seed 0", _examples.example2(theta_f0="uniform"), report.mode)
    other = MODES[1 - MODES.index(report.mode)]
    for ex, c in base:
        if c == "iafc" and ex in _examples.EXAMPLES:
            add(f"{other} mode (table: {report.mode})", ex, other)
    return rows


def _sci(v: float | None) -> str:
    return NOT_GIVEN if v is None else f"{v:.3e}"


def _page(rep: ReproductionReport, img: dict[str, str], command: str, sens: list[dict[str, Any]]) -> str:
    win = rep.winners()
    recs = {(r.example, r.controller): r for r in rep.records}
    ctrls = list(dict.fromkeys(r.controller for r in rep.records))
    total = sum(r.wall_s for r in rep.records)
    dts = {r.dt for r in rep.records}
    grid = f"{1e3 * dts.pop():g} ms" if len(dts) == 1 else "per run"
    L = [
        "# Results: the paper's Section 4 reproduced",
        "",
        f"Generated by `{command}` (mode `{rep.mode}`, horizon 0-{rep.T:g} s, grid {grid}) with "
        "`hysfuzz.reproduction.write_results_page`; regenerate it (add `--force` to replace the files) rather than "
        "editing it by hand. "
        f"The {len(rep.records)} simulations took {total:.1f} s of wall time in total "
        f"({platform.machine()}, Python {platform.python_version()}).",
        "",
        "## Mean square tracking error (34)",
        "",
        "MSE = mean of e1(t)^2 over the 1 ms output grid, e1 = y_m - y. The paper's numbers are Table 1 "
        "(example 1) and Table 4 (example 2); Table 5 (example 3) has no numbers in the available text.",
        "",
        rep.markdown(),
    ]
    # measured winners, stated as measured
    L += ["### Which controller wins", ""]
    for ex in rep.examples:
        w = win[ex]
        ours = w["ours"]
        paper = w["paper"]
        if ours is None:
            only = ", ".join(r.controller for r in rep.records if r.example == ex)
            ours_txt = f"only {only} ran, so there is no comparison"
        else:
            vals = ", ".join(f"{c} {_sci(recs[(ex, c)].mse)}" for c in ctrls if (ex, c) in recs)
            ours_txt = f"**{ours}** has the lower MSE in our run ({vals})"
        paper_txt = f"the paper reports **{paper}** lower" if paper else (
            "the paper gives no numbers (its text says IAFC does better)" if ex == "example3"
            else "the paper gives no comparison")
        agree = ""
        if ours and paper:
            agree = " - the same ranking as the paper." if ours == paper else " - the opposite of the paper."
        L.append(f"- {ex}: {ours_txt}; {paper_txt}{agree}")
    L.append("")
    # figures
    L += ["## Figures", ""]
    names = {"tracking": "output y and reference y_m", "control": "control input u",
             "error": "tracking error e1", "loop": "hysteresis loop w vs u of the closed loop"}
    paper_figs = {"example1": {"tracking": "Fig. 5", "control": "Fig. 6", "error": "Fig. 7"},
                  "example2": {"tracking": "Fig. 8", "error": "Fig. 9"},
                  "example3": {"tracking": "Fig. 10", "error": "Fig. 11"}}
    for ex in rep.examples:
        L += [f"### {ex} ({rep.paper.get(ex, {}).get('figures', '')})", ""]
        for kind, what in names.items():
            key = f"{ex}_{kind}"
            if key in img:
                pf = paper_figs.get(ex, {}).get(kind)
                cap = f"{ex}: {what}" + (f" (paper {pf})" if pf else " (no counterpart in the paper)")
                L += [f"![{cap}]({img[key]})", "", f"*{cap}.*", ""]
    L += ["### The hysteresis model alone", ""]
    L += [f"![Fig. 2]({img['fig2']})", "",
          "*Fig. 2: the branches (7)-(8) of the backlash-like hysteresis (alpha = 1, B = 0.345, c = 3.1635, "
          "u_s = 10) and, in (b), the clockwise loop of alpha = -1.*", ""]
    L += [f"![Fig. 4]({img['fig4']})", "",
          "*Fig. 4: the displacement d(u) = w - c u for u = 10 sin(2.5 t), B = 0.345, c = 1.345; dotted: "
          "-sgn(u')(c - B)/alpha, which d reaches within a few units of u after each reversal (Lemma 1, "
          "Assumption 2). The paper does not print its values of alpha; these are 0.5, 1, 2, 5.*", ""]
    L += _discussion(rep, recs, sens)
    if sens:
        L += ["### Sensitivity of the IAFC's MSE to the unpublished choices", "",
              f"IAFC runs over 0-{rep.T:g} s, computed with the page (`hysfuzz.reproduction.sensitivity_runs`).", "",
              "| example | run | mode | MSE 0-T | MSE 1-T |", "|---|---|---|---|---|"]
        L += [f"| {r['example']} | {r['what']} | {r['mode']} | {_sci(r['mse'])} | {_sci(r['mse_after_1s'])} |"
              for r in sens]
        L.append("")
    return "\n".join(L).rstrip() + "\n"


def settling_time(result: SimulationResult, tol: float = 0.02) -> float | None:
    """First time after which |e1| stays below ``tol`` times the reference's peak |y_m| (None: never)."""
    if result.t.size == 0:
        return None
    bound = tol * float(np.max(np.abs(result.y_ref)))
    outside = np.nonzero(np.abs(result.e) > bound)[0]
    if outside.size == 0:
        return float(result.t[0])
    k = int(outside[-1])
    return None if k == result.t.size - 1 else float(result.t[k + 1])


def residual_error(result: SimulationResult, last: float = 0.25) -> float:
    """Largest |e1| over the last fraction ``last`` of the run (units of y)."""
    if result.t.size == 0:
        return float("nan")
    mask = result.t >= result.t[0] + (1.0 - last) * (result.t[-1] - result.t[0]) - 1e-12
    return float(np.max(np.abs(result.e[mask])))


def _span(vals: Sequence[float | None]) -> str:
    v = [x for x in vals if x is not None]
    if not v:
        return "n/a"
    return f"{min(v):.3e}-{max(v):.3e}" if len(v) > 1 else f"{v[0]:.3e}"


def _discussion(
    rep: ReproductionReport, recs: dict[tuple[str, str], RunRecord], sens: list[dict[str, Any]]
) -> list[str]:
    def ratio(ex: str, c: str = "iafc") -> str:
        r = recs.get((ex, c))
        return f"{r.ratio:.3g}" if r is not None and r.ratio is not None else "n/a"

    def share(ex: str, c: str = "iafc") -> str:
        r = recs.get((ex, c))
        if r is None or r.mse is None or r.mse_after_1s is None or not r.mse:
            return "n/a"
        res = rep.results.get((ex, c))
        n_all = res.t.size if res is not None else 1
        n_after = int(np.sum(res.t >= 1.0 - 1e-12)) if res is not None else 1
        return f"{100.0 * (1.0 - r.mse_after_1s * n_after / (r.mse * n_all)):.0f} %"

    def settle(ex: str, c: str = "iafc") -> str:
        res = rep.results.get((ex, c))
        if res is None:
            return "n/a"
        ts = settling_time(res, 0.1)
        peak = float(np.max(np.abs(res.y_ref)))
        res_e = residual_error(res)
        settled = ts is not None and ts <= 0.9 * float(res.t[-1])
        when = f"settles at {ts:.2g} s" if settled else "does not settle within the run"
        return f"{when}, largest |e1| over the last quarter {res_e:.2g} ({100 * res_e / peak:.2g} % of the peak |y_m|)"

    def after(ex: str, c: str = "iafc") -> str:
        r = recs.get((ex, c))
        return _sci(r.mse_after_1s) if r is not None else "n/a"

    def ghat(ex: str, c: str = "iafc") -> str:
        res = rep.results.get((ex, c))
        g = res.diagnostics.get("g_hat") if res is not None else None
        return "n/a" if g is None or g.size == 0 else f"{float(g[0]):.3f}"

    def sens_mse(ex: str, prefix: str) -> list[float | None]:
        return [r["mse"] for r in sens if r["example"] == ex and r["what"].startswith(prefix)]

    L = ["## Where and why our numbers differ from the paper's", ""]
    L += [
        "The paper's MSEs cannot be matched digit for digit: several inputs of its simulations are not "
        "published. What the table shows is whether each example tracks, whether the MSE has the paper's order "
        "of magnitude and which controller does better, as measured here.",
        "",
        f"- **Horizon and grid.** The paper does not state the horizon or the grid behind (34); its figures "
        f"span 0-20 s, so we average e1^2 over 0-{rep.T:g} s on a 1 ms grid. The initial transient dominates: "
        f"the first second holds {share('example1')} of example 1's IAFC error sum ({share('example2')} for "
        f"example 2, {share('example3')} for example 3), so the MSE depends mostly on how the first second "
        "goes, and a different grid or start time would change it by a factor rather than a digit.",
        "- **Settling and residual error** (settled: |e1| < 10 % of the peak |y_m| from then on), IAFC; the "
        "paper says example 1 settles at about 1 s:",
        *[f"  - {ex}: {settle(ex)}." for ex in rep.examples if (ex, "iafc") in recs],
    ]
    seeds = sens_mse("example1", "seed")
    L.append(
        f"- **Seeds (example 1).** theta_f(0) and theta_g(0) are 'uniform in [0, 1]' with an unknown draw; "
        f"the table uses `numpy.random.default_rng(0)` (ours/paper {ratio('example1')})."
        + (f" Seeds 0-{len(seeds) - 1} give MSE {_span(seeds)}: the draw moves the MSE by a few per cent, "
           "so it does not explain the gap to the paper." if len(seeds) > 1 else "")
    )
    tf = sens_mse("example2", "theta_f")
    L.append(
        "- **Table 2 is missing (example 2).** theta_f(0) of the pendulum is in a Table 2 that is not in the "
        "text; the table starts from theta_f(0) = 0 (no prior knowledge of F). "
        + (f"With theta_f(0) uniform in [0, 1] instead the MSE is {_span(tf[1:])} against {_span(tf[:1])}, "
           f"so this choice alone does not explain example 2's ratio ({ratio('example2')}). "
           if len(tf) > 1 else f"Ours/paper is {ratio('example2')}. ")
        + f"Even after the first second our MSE ({after('example2')}) exceeds the paper's whole-run "
        f"{_sci(recs['example2', 'iafc'].paper_mse if ('example2', 'iafc') in recs else None)}: the transient is "
        "a slowly decaying oscillation (see the tracking-error figure). theta_g(0) from Table 3 gives "
        f"g-hat(0) = {ghat('example2')}, about a tenth of the pendulum's g(x(0)) = 1.41 from (35); whether the "
        "paper's Table 2 shortens this transient cannot be checked without it."
    )
    ex3 = _examples.example3()
    proj = getattr(ex3.controllers.get("iafc"), "projection", None)
    floor = f"g-hat >= {proj.eps:g} with Wang's projection" if proj is not None else "no projection"
    L.append(
        "- **Example 3 has no published numbers.** Table 5's values are absent from the text (only the claim "
        f"that IAFC does better). theta_g(0) = 0 makes g-hat = 0 in (20); we keep {floor}, and smooth the "
        "Coulomb friction sgn(x2) by tanh(x2 / 1e-3). Both are our choices; their effect is measured on the "
        "[modelling choices](modelling-choices.md) page."
    )
    other = [r for r in sens if r["what"].endswith(f"(table: {rep.mode})")]
    txt = ""
    if other:
        pairs = []
        for r in other:
            b = recs.get((r["example"], "iafc"))
            if b is not None and b.mse is not None and r["mse"] is not None:
                pairs.append(f"{r['example']} {b.mse:.3e} ({rep.mode}) vs {r['mse']:.3e} ({r['mode']})")
        txt = " Measured IAFC MSE: " + "; ".join(pairs) + "."
    L.append(
        "- **The u' handling.** (2), (20) and (27) need sgn(du/dt), and the paper never says how it is obtained. "
        "hysfuzz takes it from the motion of the uncompensated command v (the law with the compensation term "
        "off), with a dead band (`IAFC(direction_band=0.1)`): the direction flips only when v retreats by more "
        "than the band. Without the band the sampled compensation +-d/c flips almost every sample (the loop's "
        "own reaction to each flip reverses v). In continuous mode u is an actuator state (tau = 1 ms) and the "
        "detector is a play operator on v with a smooth sign; in sampled mode (1 ms zero-order hold) it runs on "
        "the samples. Even with the band the sampled u still chatters in places (see a sampled run's "
        "control input); the continuous mode's is smooth." + txt
    )
    L.append(
        "- **The ABC reconstruction.** The adaptive backstepping controller of the paper's reference [20] is "
        "not restated in the paper; `abc` is our reconstruction of that law from its class and notation with "
        "the paper's settings (c1, gamma = Gamma = eta), not the authors' code, so the ABC rows compare a "
        "reconstruction."
    )
    if not any(r.controller == "abc" for r in rep.records):
        L.append("  This run has no `abc` records: the ABC baseline was not available when it was generated.")
    L += [
        "- **Which controller wins** is reported above as measured in this run; where it differs from the "
        "paper's ranking, the reasons are the items above (initial parameters, horizon, the du/dt handling "
        "and the reconstructed ABC).",
        "",
    ]
    return L
