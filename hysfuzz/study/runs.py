r"""Studies beyond the paper. :func:`hysteresis_study`: how controllers designed for the backlash-like model
cope with other hysteresis models.

The paper's controller (20) assumes Assumption 2, :math:`d(u) = w - c u = -\mathrm{sgn}(\dot u)\,d`: the
displacement is a constant whose sign is set by the direction of the input. The study takes example 1's
controllers (the IAFC, and the ABC once it is in ``scenario.controllers``), all designed for the paper's
backlash-like model (c = 3.1635, d = (c - B)/alpha = 2.8185), and runs them against other models whose loops
have the same slope c and a displacement of the same size :math:`\rho` (:func:`study_models`). Each run
records the tracking MSE (34) and two measures of how far the model is from Assumption 2 along the run:

- ``d_rms``: :math:`\mathrm{rms}(d(u) + s\,\rho) / \rho`, with :math:`d(u) = w - c u` of the true model, s
  the sign of the increments of the recorded input u and :math:`\rho` the nominal d (0 when Assumption 2
  holds exactly);
- ``sign_agreement``: the share of samples with the input moving where :math:`\mathrm{sgn}\,d(u) = -s`
  (1 when the displacement opposes the motion as assumed; about 0 for a clockwise loop).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._text import num
from .._validate import positive
from ..controllers.feedforward import FeedForwardCompensated
from ..errors import ParameterError
from ..examples import example1
from ..hysteresis import (
    Backlash,
    BacklashLike,
    BoucWen,
    DeadZone,
    GeneralizedDuhem,
    HysteresisModel,
    PrandtlIshlinskii,
)
from ..scenario import Scenario
from ..simulation import MODES, check_size, simulate
from ..simulation.run import check_horizon

__all__ = ["study_models", "hysteresis_study", "HysteresisStudy", "StudyRun", "MODEL_NAMES"]

MODEL_NAMES = ("backlash_like", "bouc_wen", "duhem", "prandtl_ishlinskii", "backlash", "dead_zone")


def study_models(nominal: BacklashLike | None = None) -> dict[str, HysteresisModel]:
    r"""The models of the study, with the nominal model's slope c and displacement size :math:`\rho`.

    With :math:`\rho = (c - B)/\alpha` of the nominal backlash-like model (default: the paper's):

    - ``backlash_like``: the nominal model itself;
    - ``bouc_wen``: :math:`k = c + \rho`, :math:`a = c/k`, A = 1, beta = gamma = 1/2, n = 1, so
      :math:`a k = c`, :math:`(1 - a) k z_0 = \rho` and z approaches :math:`\pm z_0` at the rate 1 per unit of
      u (as the nominal model with alpha = 1) but with the opposite sense (clockwise);
    - ``duhem``: an asymmetric backlash-like Duhem model, ascending rate :math:`2\alpha/3`, descending
      :math:`2\alpha` (displacements :math:`-1.5\rho` rising, :math:`+0.5\rho` falling: the same mean width);
    - ``prandtl_ishlinskii``: 8 plays, equal weights c/8, thresholds on :math:`[0, 2\rho/c]`
      (:meth:`PrandtlIshlinskii.uniform`: :math:`\sum p_i r_i = \rho`);
    - ``backlash``: a play of half-width :math:`\rho/c` and slope c (:math:`|d| \le \rho`);
    - ``dead_zone``: slope c, band :math:`\pm\rho/c` (:math:`|d| \le \rho`).
    """
    nom = BacklashLike(1.0, 0.345, 3.1635) if nominal is None else nominal
    if not isinstance(nom, BacklashLike):
        raise ParameterError(f"nominal must be a BacklashLike model (got {type(nom).__name__})")
    c, rho = nom.slope, nom.displacement_bound
    k = c + rho
    return {
        "backlash_like": nom,
        "bouc_wen": BoucWen(k=k, a=c / k, A=1.0, beta=0.5, gamma=0.5, n=1.0),
        "duhem": GeneralizedDuhem.backlash_like(2.0 * nom.alpha / 3.0, nom.B, c, alpha_down=2.0 * nom.alpha),
        "prandtl_ishlinskii": PrandtlIshlinskii.uniform(c, rho, 8),
        "backlash": Backlash(rho / c, c),
        "dead_zone": DeadZone(c, rho / c),
    }


@dataclass
class StudyRun:
    """One closed-loop run of the study (signals decimated for plotting)."""

    model: str
    controller: str
    mode: str
    status: str
    mse: float
    mse_after_1s: float
    d_rms: float
    sign_agreement: float
    wall_s: float
    message: str = ""
    t: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    u: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    omega: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    e: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready numbers (no signals); a number that is missing (a failed run, a short T) is None."""
        return {"model": self.model, "controller": self.controller, "mode": self.mode, "status": self.status,
                "mse": self.mse, "mse_after_1s": self.mse_after_1s, "d_rms": self.d_rms,
                "sign_agreement": self.sign_agreement,
                "wall_s": self.wall_s, "message": self.message}


@dataclass
class HysteresisStudy:
    """The result of :func:`hysteresis_study`: the runs, the models and the nominal c and rho."""

    scenario: str
    T: float
    c: float
    rho: float
    models: dict[str, HysteresisModel]
    runs: list[StudyRun]
    #: Sample time (sampled mode) or output grid step (continuous mode) of every run, s.
    dt: float = 1e-3

    def run(self, model: str, controller: str, mode: str) -> StudyRun:
        """The run of ``controller`` against ``model`` in ``mode``."""
        for r in self.runs:
            if (r.model, r.controller, r.mode) == (model, controller, mode):
                return r
        raise ParameterError(f"no run for model={model!r}, controller={controller!r}, mode={mode!r}")

    def mse_table(self) -> dict[str, dict[str, float]]:
        """``{model: {"controller/mode": mse}}`` (NaN for a failed run)."""
        out: dict[str, dict[str, float]] = {}
        for r in self.runs:
            out.setdefault(r.model, {})[f"{r.controller}/{r.mode}"] = r.mse if r.status == "ok" else float("nan")
        return out

    def table(self) -> str:
        """A plain-text table: one line per run, with the MSE relative to the nominal model's."""
        nominal = {(r.controller, r.mode): r.mse for r in self.runs if r.model == "backlash_like"}
        head = f"{'model':<20} {'controller':<12} {'mode':<11} {'MSE':>11} {'/nominal':>9} {'MSE t>1s':>11} " \
               f"{'d_rms':>7} {'sgn agree':>9}  status"
        lines = [f"{self.scenario}, T = {num(self.T, 'g')} s; controllers designed for the backlash-like model "
                 f"(c = {num(self.c, 'g')}, d = {num(self.rho, 'g')})", head, "-" * len(head)]
        for r in self.runs:
            ref = nominal.get((r.controller, r.mode), nominal.get((r.controller.removesuffix("_ff"), r.mode)))
            ok = r.status == "ok"
            ratio = _num(r.mse / ref if ref and ok else None, 9, ".3f")
            mse = _num(r.mse, 11, ".4e") if ok else f"{'failed':>11}"
            mse1 = _num(r.mse_after_1s, 11, ".4e") if ok else f"{'failed':>11}"
            lines.append(f"{r.model:<20} {r.controller:<12} {r.mode:<11} {mse} {ratio} {mse1} "
                         f"{_num(r.d_rms, 7, '.3f')} {_num(r.sign_agreement, 9, '.3f')}  "
                         f"{r.status}{': ' + r.message if r.message else ''}")
        lines.append("d_rms = rms(d(u) + sgn(du/dt) d)/d (0: Assumption 2 exact); sgn agree = share of samples with "
                     "sgn d(u) = -sgn(du/dt)")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: the nominal c and d, the models' parameters and every run's numbers."""
        return {
            "scenario": self.scenario, "T": self.T, "dt": self.dt, "c": self.c, "d": self.rho,
            "models": {nm: {"class": type(m).__name__, "parameters": m.parameters, "slope": m.slope,
                            "displacement_bound": m.displacement_bound} for nm, m in self.models.items()},
            "runs": [r.to_dict() for r in self.runs],
        }


def _num(v: float | None, width: int, fmt: str) -> str:
    """``v`` formatted right-aligned in ``width`` (:func:`hysfuzz._text.num`), "n/a" when missing or NaN."""
    return num(v, fmt, nan="n/a", width=width)


def _assumption_measures(u: np.ndarray, omega: np.ndarray, c: float, rho: float) -> tuple[float, float]:
    """(d_rms, sign_agreement) along a run, with sgn(du/dt) from the increments of the recorded u."""
    d = omega - c * u
    s = np.concatenate(([0.0], np.sign(np.diff(u))))
    d_rms = float(np.sqrt(np.mean((d + s * rho) ** 2)) / rho)
    moving = s != 0
    agree = float(np.mean(np.sign(d[moving]) == -s[moving])) if np.any(moving) else float("nan")
    return d_rms, agree


def hysteresis_study(
    scenario: Scenario | None = None,
    *,
    models: dict[str, HysteresisModel] | Iterable[str] | None = None,
    modes: Sequence[str] = MODES,
    T: float | None = None,
    dt: float = 1e-3,
    compensate: bool = True,
    decimate: int = 1,
    progress: Any = None,
) -> HysteresisStudy:
    r"""Run every controller of ``scenario`` against every model (:func:`study_models`).

    Parameters
    ----------
    scenario : Scenario, optional
        Default :func:`hysfuzz.examples.example1`; its plant's hysteresis must be a :class:`BacklashLike`
        model, the one its controllers are designed for.
    models : dict or iterable of str, optional
        Models by name, or names out of :data:`MODEL_NAMES` (default all of them).
    modes : sequence of str
        Simulation modes (default both, ``"continuous"`` and ``"sampled"``).
    T : float, optional
        Horizon (s), default the scenario's.
    dt : float
        Sample time (sampled mode) or output grid step (continuous mode) of every run, s; ``0 < dt <= T``, with
        T a whole number of dt steps (the rules of :func:`~hysfuzz.simulation.simulate`, checked before any run).
    compensate : bool
        Also run, against the Prandtl-Ishlinskii model, the IAFC (if the scenario has one) behind the model's
        analytic inverse (:class:`FeedForwardCompensated`), redesigned for the compensated input stage w = v
        (c = 1, d = 0), under the name ``iafc_ff``.
    decimate : int
        Keep every ``decimate``-th sample of u, w, e for the figures (1: all; an even value would hide the
        sample-to-sample alternation of the sampled-mode command).
    progress : callable, optional
        Called with a one-line description before each run (e.g. ``click.echo``).

    Returns
    -------
    HysteresisStudy
        Failed runs (e.g. the IAFC's g-hat collapsing) are recorded with their status, not raised.
    """
    sc = example1() if scenario is None else scenario
    if not isinstance(sc, Scenario):
        raise ParameterError(f"scenario must be a Scenario (got {type(sc).__name__})")
    nominal = sc.plant.hysteresis
    if not isinstance(nominal, BacklashLike):
        raise ParameterError(f"the scenario's hysteresis must be BacklashLike (got {type(nominal).__name__})")
    all_models = study_models(nominal)
    if models is None:
        chosen = all_models
    elif isinstance(models, dict):
        chosen = dict(models)
        for nm, m in chosen.items():
            if not isinstance(m, HysteresisModel):
                raise ParameterError(f"models[{nm!r}] must be a HysteresisModel (got {type(m).__name__})")
    else:
        names = list(models)
        bad = [n for n in names if n not in all_models]
        if bad:
            raise ParameterError(f"unknown model name(s) {bad}; known: {list(MODEL_NAMES)}")
        chosen = {n: all_models[n] for n in names}
    modes = tuple(modes)
    for md in modes:
        if md not in MODES:
            raise ParameterError(f"mode must be one of {MODES} (got {md!r})")
    if not modes:
        raise ParameterError("modes must name at least one simulation mode")
    if isinstance(decimate, bool) or not isinstance(decimate, int) or decimate < 1:
        raise ParameterError(f"decimate must be a positive integer (got {decimate!r})")
    if T is not None:
        T = positive("T", T)  # before any run
    _, dt, _ = check_horizon(sc.T if T is None else T, dt)
    for cname in sc.controllers:
        check_size(sc, cname, sc.T if T is None else T, dt)
    c, rho = nominal.slope, nominal.displacement_bound
    runs: list[StudyRun] = []
    for mname, model in chosen.items():
        sc_m = sc.replace(plant=sc.plant.with_hysteresis(model))
        ctrls = dict(sc.controllers)
        if compensate and isinstance(model, PrandtlIshlinskii) and "iafc" in ctrls and model.r[0] == 0.0:
            ctrls["iafc_ff"] = FeedForwardCompensated(ctrls["iafc"].replace(c=1.0, d=0.0), model.inverse())
        for cname, ctrl in ctrls.items():
            for md in modes:
                if progress is not None:
                    progress(f"{mname} / {cname} / {md}")
                res = simulate(sc_m, ctrl, mode=md, T=T, dt=dt, raise_on_failure=False)
                d_rms, agree = _assumption_measures(res.u, res.omega, c, rho)
                sl = slice(None, None, decimate)
                runs.append(StudyRun(
                    model=mname, controller=cname, mode=md, status=res.status, mse=res.mse(),
                    mse_after_1s=res.mse(after=1.0) if res.t[-1] > 1.0 else float("nan"), d_rms=d_rms,
                    sign_agreement=agree, wall_s=res.wall_s,
                    message=res.message.split(";")[0] if res.status != "ok" else "",
                    t=res.t[sl], u=res.u[sl], omega=res.omega[sl], e=res.e[sl],
                ))
    return HysteresisStudy(scenario=sc.name, T=float(sc.T if T is None else T), c=c, rho=rho, models=chosen,
                           runs=runs, dt=dt)
