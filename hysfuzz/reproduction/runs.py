"""The runs of the paper's Section 4: one example with one controller, and every example with every controller.

:func:`run_example` is one closed-loop run with its files (the ``hysfuzz run`` verb); :func:`reproduce` runs
every example with every controller in its ``scenario.controllers`` (``"iafc"``, and ``"abc"`` where it is
defined), compares the mean square errors (34) with the paper's Tables 1, 4 and 5 and writes the table, the
figures and a JSON summary (the ``hysfuzz reproduce`` verb).

Every file is written atomically (temporary file in the same folder, then :func:`os.replace`), and every target
is checked before any simulation starts: an existing file is an :class:`~hysfuzz.errors.OutputExistsError`
unless ``force``.
"""

from __future__ import annotations

import inspect
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import examples as _examples
from .._io import dumps
from .._preflight import staged_folder
from ..errors import ParameterError
from ..scenario import Scenario
from ..simulation import MODES, SimulationResult, check_size, simulate
from ..simulation.effort import chattering_note, effort
from ..simulation.run import check_horizon
from ._files import _atomic_write, _refuse_existing, _save_figure
from .metrics import reversals_per_20s
from .records import ReproductionReport, RunRecord, RunReport

__all__ = ["run_example", "reproduce", "UNITS"]

#: units of the output y and of the input u of each example, for the axis labels (empty: dimensionless)
UNITS: dict[str, tuple[str, str]] = {
    "example1": ("", ""),
    "example2": ("rad", "N"),
    "example3": ("rad", "N m"),
}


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
    T, dt, _ = check_horizon(T, dt)  # simulate()'s rules, checked before any run
    return T, dt


def _record(sc: Scenario, ctrl: str, res: SimulationResult, T: float, dt: float) -> RunRecord:
    ok = res.status == "ok"
    mse = res.mse() if ok else None
    after = res.mse(after=1.0) if ok and res.t[-1] >= 1.0 else None
    return RunRecord(
        example=sc.name, controller=ctrl, mode=res.mode, mse=mse, mse_after_1s=after,
        paper_mse=sc.paper_mse.get(ctrl), wall_s=float(res.wall_s), T=T, dt=dt, status=res.status,
        message=res.message, paper_table=str(sc.paper.get("table", "")).split(" (")[0],
        max_abs_u=float(np.max(np.abs(res.u))) if ok else None,
        reversals=reversals_per_20s(res) if ok else None,
        u_max=sc.u_max if math.isfinite(sc.u_max) else None,
        **(effort(res.t, res.u, res.u_max) if ok and res.t.size > 1 else {}),
    )


def _with_bound(sc: Scenario, u_max: float | None) -> Scenario:
    """``sc`` with the saturation ``u_max`` (None: as it is; inf: none)."""
    return sc if u_max is None else sc.replace(u_max=u_max)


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
    u_max: float | None = None,
    measure: str | None = None,
    noise: float = 0.0,
    quantum: float = 0.0,
    delay: int = 0,
    observer: str | None = None,
    observer_eps: float | None = None,
    levant_L: float | None = None,
    noise_seed: int = 0,
    before_commit: Callable[[RunReport], Any] | None = None,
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
        Overwrite existing files of this run in ``out`` (other files in ``out`` stay). The files are written
        into a hidden staging folder and moved into ``out`` when all are complete.
    data : sequence of {"npz", "csv"}
        Which time-series files to write into ``out``.
    u_max : float, optional
        Actuator saturation (units of u; ``inf`` for none); default the scenario's (the examples: the
        paper's u_s = 10).
    measure : str or None
        ``"y"`` for output feedback (``docs/output-feedback.md``): with ``measure="y"`` and an ``observer``, the
        controller consumes the estimate from the measured output (:meth:`Scenario.output_feedback`, whose
        keywords the following are), in both modes; None: the whole state (no sensor).
    noise : float
        Standard deviation of the sensor's Gaussian noise (units of y).
    quantum : float
        The sensor's quantization step (units of y; 0: none).
    delay : int
        The sensor's delay in samples.
    observer : str or None
        The state estimator, ``"high-gain"``, ``"levant"``, ``"luenberger"`` or ``"kalman"`` (required with
        ``measure``).
    observer_eps : float, optional
        The observer's speed parameter eps (s); default the observer's.
    levant_L : float, optional
        Levant's Lipschitz constant L; default the observer's.
    noise_seed : int
        Seed of the sensor's noise (:meth:`Scenario.output_feedback`'s ``seed``).
    before_commit : callable, optional
        Called with the finished report (its ``files`` the final paths in ``out``) while the files are still
        staged: if it raises, nothing is moved into ``out`` (the CLI renders its summary here, so that a summary
        that cannot be printed leaves no files behind). Called without ``out`` too.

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
    sc = _with_bound(_scenario(example, seed, notes), u_max)
    sc = _with_feedback(sc, measure=measure, noise=noise, quantum=quantum, delay=delay, observer=observer,
                        observer_eps=observer_eps, levant_L=levant_L, noise_seed=noise_seed,
                        **({"sample_time": dt} if observer == "kalman" else {}))  # the Kalman gain is for dt
    sc.controller(controller)  # unknown controller: ParameterError before any work
    T, dt = _check_grid(sc.T if T is None else T, dt)
    check_size(sc, controller, T, dt)
    if sc.paper_mse.get(controller) is not None and abs(T - sc.T) > 1e-12:
        notes.append(f"the paper's MSE covers 0-{sc.T:g} s and this run 0-{T:g} s: the ratio is not a comparison")

    def _report(res: SimulationResult, rec: RunRecord, files: dict[str, Path]) -> RunReport:
        if rec.chattering:
            notes.append(chattering_note(res.t, rec.reversals_per_s, rec.time_at_bound, rec.u_max))
        return RunReport(result=res, record=rec, files=files, notes=notes, total_s=time.perf_counter() - t0)

    if out is None:
        res = _run_one(sc, controller, mode, T, dt, strict=True)
        rep = _report(res, _record(sc, controller, res, T, dt), {})
        if before_commit is not None:
            before_commit(rep)
        return rep
    # the run's files are written into a staging folder and moved into out/ when all are complete (and
    # before_commit has returned); other files in out/ stay (several runs share a folder)
    with staged_folder(out, name="out", replace=False) as st:
        d = st.target
        stem = f"{sc.name}_{controller}_{mode}"
        targets = {k: d / f"{stem}_{k}.png" for k in ("tracking", "control", "error", "loop")}
        targets.update({k: d / f"{stem}.{k}" for k in data})
        _refuse_existing(targets.values(), force)
        res = _run_one(sc, controller, mode, T, dt, strict=True)
        rec = _record(sc, controller, res, T, dt)
        for k, fig in _figure_set(sc.name, [res], [controller]).items():
            _save_figure(fig, st.path(targets[k]))
        if "npz" in data:
            res.save(st.path(targets["npz"]))
        if "csv" in data:
            res.to_csv(st.path(targets["csv"]))
        files = {k: targets[k] for k in (*("tracking", "control", "error", "loop"), *data)}
        rep = _report(res, rec, files)
        if before_commit is not None:
            before_commit(rep)  # still staged: a failure here leaves out/ as it was
    return rep


def feedback_options(*, measure: str | None, observer: str | None, noise_seed: int = 0,
                     **kw: Any) -> dict[str, Any] | None:
    """The keywords of :meth:`hysfuzz.Scenario.output_feedback` from those of ``run`` / ``hysfuzz run``'s options
    (``noise_seed`` is its ``seed``), or None without ``measure``; refused: an output-feedback option without
    ``measure``, ``measure`` without an ``observer``."""
    kw["seed"] = noise_seed
    if measure is None:
        given = {k: v for k, v in kw.items() if v not in (None, 0, 0.0)} | ({"observer": observer} if observer else {})
        if given:
            name = "noise_seed" if sorted(given)[0] == "seed" else sorted(given)[0]
            raise ParameterError(f"{name} is an output-feedback option and needs measure='y' (--measure y)")
        return None
    if observer is None:
        raise ParameterError("measure='y' needs an observer (--observer high-gain, levant, luenberger or kalman): the "
                             "controllers use the whole state")
    return {"measure": measure, "observer": observer, **kw}


def _with_feedback(sc: Scenario, **feedback: Any) -> Scenario:
    """The scenario with output feedback when ``measure`` is given (:func:`feedback_options`)."""
    opts = feedback_options(**feedback)
    return sc if opts is None else sc.output_feedback(opts.pop("measure"), **opts)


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
    u_max: float | None = None,
    unbounded: bool = True,
    before_commit: Callable[[ReproductionReport], Any] | None = None,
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
        Replace an existing, non-empty ``out`` folder as a whole (otherwise OutputExistsError before anything
        runs). The folder is built in a hidden staging folder beside ``out`` under a lock file and renamed into
        place when every file is written: an interrupted run leaves the old folder as it was, and a second
        process writing the same ``out`` meanwhile is refused (OutputLockedError).
    progress : bool
        Show a tqdm progress bar on stderr.
    examples : sequence of str or Scenario, optional
        Default: the paper's three examples (``hysfuzz.examples.EXAMPLES``).
    T : float, optional
        Horizon (s) of every run; default each scenario's (the paper's 20 s). Shorter for quick checks.
    dt : float
        Output grid step / sample time (s).
    u_max : float, optional
        Actuator saturation of every run (units of u; ``inf`` for none); default each scenario's (the
        examples: the paper's u_s = 10, the reading of the paper).
    unbounded : bool
        Also run every bounded scenario without its bound (``u_max = du_max = inf``), in
        ``report.unbounded`` (nothing is written for it but its table in the summary).
    before_commit : callable, optional
        Called with the finished report while ``out`` is still staged: if it raises, ``out`` is left as it was
        (the CLI renders its summary here). Called without ``out`` too.

    Returns
    -------
    ReproductionReport
    """
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES} (got {mode!r})")
    scenarios = [_with_bound(sc, u_max) for sc in _scenarios(examples)]
    for sc in scenarios:
        Tx, dtx = _check_grid(sc.T if T is None else T, dt)
        for c in sc.controllers:
            check_size(sc, c, Tx, dtx)
    if out is None:
        report = _reproduce(scenarios, mode, None, progress, T, dt, unbounded)
        if before_commit is not None:
            before_commit(report)
        return report
    # complete folder or none: built in a staging folder under a lock, renamed into place when complete
    with staged_folder(out, name="out", force=force, replace=True) as st:
        report = _reproduce(scenarios, mode, st, progress, T, dt, unbounded)
        if before_commit is not None:
            before_commit(report)  # still staged: a failure here leaves out as it was
    return report


def _reproduce(scenarios: list[Scenario], mode: str, st: Any, progress: bool, T: float | None,
               dt: float, unbounded: bool = True) -> ReproductionReport:
    out = None if st is None else st.target
    targets = {} if out is None else _targets(out, scenarios)
    jobs = [(sc, c) for sc in scenarios for c in sc.controllers]
    free = [sc.replace(u_max=math.inf, du_max=math.inf) for sc in scenarios if sc.limits is not None]
    free_jobs = [(sc, c) for sc in free for c in sc.controllers] if unbounded else []
    from tqdm import tqdm  # the console bar (stderr): tqdm.auto warns in notebooks without ipywidgets

    t0 = time.perf_counter()
    records, results = [], {}
    # runs, then figures per example, then the rest
    steps = len(jobs) + len(free_jobs) + (len(scenarios) + 1 if out is not None else 0)
    bar = tqdm(total=steps, desc=f"hysfuzz reproduce ({mode})", unit="step", disable=not progress, leave=False)
    try:
        for sc, c in jobs:
            bar.set_postfix_str(f"{sc.name} {c}")
            Tx, dtx = _check_grid(sc.T if T is None else T, dt)
            res = _run_one(sc, c, mode, Tx, dtx)
            results[(sc.name, c)] = res
            records.append(_record(sc, c, res, Tx, dtx))
            bar.update()
        free_records = []
        for sc, c in free_jobs:
            bar.set_postfix_str(f"{sc.name} {c} (unbounded)")
            Tx, dtx = _check_grid(sc.T if T is None else T, dt)
            free_records.append(_record(sc, c, _run_one(sc, c, mode, Tx, dtx), Tx, dtx))
            bar.update()
        Ts = {r.T for r in records}
        paper = {sc.name: dict(sc.paper) for sc in scenarios}
        Tr = Ts.pop() if len(Ts) == 1 else float("nan")
        report = ReproductionReport(records=records, mode=mode, T=Tr, results=results, paper=paper)
        if free_records:
            report.unbounded = ReproductionReport(records=free_records, mode=mode, T=Tr, paper=paper)
        if out is not None:
            _write_report(report, scenarios, targets, bar, t0, st)
    finally:
        bar.close()
    report.wall_s = time.perf_counter() - t0
    return report


def _write_report(
    report: ReproductionReport, scenarios: Sequence[Scenario], targets: dict[str, Path], bar: Any, t0: float,
    st: Any,
) -> None:
    from .. import plots

    figs: dict[str, Path] = {}
    for sc in scenarios:
        bar.set_postfix_str(f"{sc.name} figures")
        res = [report.results[(sc.name, c)] for c in sc.controllers]
        for kind, fig in _figure_set(sc.name, res, list(sc.controllers)).items():
            _save_figure(fig, st.path(targets[f"{sc.name}_{kind}"]))
            figs[f"{sc.name}_{kind}"] = targets[f"{sc.name}_{kind}"]
        bar.update()
    bar.set_postfix_str("Figs 2, 4, table, summary")
    for k, fig in (("fig2", plots.plot_fig2()), ("fig4", plots.plot_fig4())):
        _save_figure(fig, st.path(targets[k]))
        figs[k] = targets[k]
    report.figures = figs
    files = dict(figs)
    for k, text in (("table_md", report.markdown()), ("table_csv", report.csv())):
        _atomic_write(st.path(targets[k]), text.encode())
        files[k] = targets[k]
    files["summary"] = targets["summary"]
    report.files = files
    report.wall_s = time.perf_counter() - t0  # so far: every run and figure, all but the summary itself
    _atomic_write(st.path(targets["summary"]), (dumps(report.to_dict(), indent=2) + "\n").encode())
    bar.update()
