"""The design check of a scenario's IAFC: what ``hysfuzz design --scenario FILE.py:build`` prints.

:func:`design_report` gathers Lambda (22), P (28), the error poles (15), P b, the adaptation speeds the gains
imply, and checks the assumptions the design rests on, on the region the fuzzy bases cover:

* Assumption 1: g(x, t) keeps one sign (> 0) over the box spanned by the g-basis centres and t in [0, T];
* the hysteresis: c > B > 0 for the backlash-like model (2), and the IAFC's c and d equal to the model's slope
  and the Lemma 1 bound (c - B)/alpha;
* the reference stays inside the spans of both bases (outside, the basis functions saturate and the fuzzy
  systems extrapolate a constant);
* g-hat(0) = theta_g(0)^T eta lies in the range of g (a far-off start slows the first seconds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._text import complex_num, num
from .controllers.iafc import IAFC
from .design import companion, error_poles
from .errors import ParameterError
from .hysteresis import BacklashLike
from .scenario import Scenario

__all__ = ["DesignReport", "design_report"]


@dataclass
class DesignReport:
    """What :func:`design_report` finds.

    ``checks`` maps a check's name to ``(ok, message)``: the conditions the design rests on (Assumption 1,
    c > B, the IAFC's c and d); ``advice`` the same for advisory ones (the reference inside the bases' spans,
    g-hat(0) against g) that do not make :attr:`ok` false.
    """

    scenario: str
    controller: str
    k: np.ndarray
    Lambda: np.ndarray
    P: np.ndarray
    Q: np.ndarray | None
    poles: np.ndarray
    Pb: np.ndarray
    speeds: dict[str, float]
    g_range: tuple[float, float]
    checks: dict[str, tuple[bool, str]] = field(default_factory=dict)
    advice: dict[str, tuple[bool, str]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when every check passes."""
        return all(ok for ok, _ in self.checks.values())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (poles as [re, im] pairs)."""
        return {
            "scenario": self.scenario, "controller": self.controller, "k": self.k.tolist(),
            "Lambda": self.Lambda.tolist(), "P": self.P.tolist(), "Q": None if self.Q is None else self.Q.tolist(),
            "poles": [[float(np.real(z)), float(np.imag(z))] for z in self.poles], "Pb": self.Pb.tolist(),
            "speeds": dict(self.speeds), "g_range": list(self.g_range),
            "checks": {k: {"ok": ok, "message": msg} for k, (ok, msg) in self.checks.items()}, "ok": self.ok,
            "advice": {k: {"ok": ok, "message": msg} for k, (ok, msg) in self.advice.items()},
        }

    def lines(self) -> list[str]:
        """The report as text lines."""

        def mat(a: np.ndarray) -> str:
            return np.array2string(np.asarray(a, dtype=float), precision=6, suppress_small=True, separator=", ")

        s = self.speeds
        slow = s["slowest_pole"]
        out = [f"{self.scenario} / {self.controller}: k = [{', '.join(num(v, 'g') for v in self.k)}]",
               f"error poles (15): {', '.join(complex_num(z) for z in self.poles)}",
               f"Lambda (22) = {mat(self.Lambda)}"]
        if self.Q is not None:
            out.append(f"Q = {mat(self.Q)}")
        out += [f"P (28) = {mat(self.P)}", f"P b = {mat(self.Pb)}  (the weight of e in e^T P b, (26)-(27))"]
        out.append(f"adaptation speed per unit e^T P b: theta_f {num(s['theta_f'])}/s (gamma1), theta_g "
                   f"{num(s['theta_g'])}/s per unit u (gamma2 c); per unit e1: theta_f {num(s['theta_f_per_e1'])}/s")
        out.append(f"slowest error pole: {num(slow)} 1/s (time constant {num(1 / slow if slow else math.inf)} s)")
        out.append(f"g over the g-basis span and t in [0, T]: [{num(self.g_range[0])}, {num(self.g_range[1])}]")
        for name, (ok, msg) in self.checks.items():
            out.append(f"{'ok  ' if ok else 'FAIL'} {name}: {msg}")
        for name, (ok, msg) in self.advice.items():
            out.append(f"{'ok  ' if ok else 'warn'} {name}: {msg}")
        return out


def _box(basis: Any, m: int) -> np.ndarray:
    axes = [np.linspace(c[0], c[-1], m) for c in basis.centres]
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def design_report(scenario: Scenario, controller: str = "iafc", *, grid: int = 21, times: int = 11) -> DesignReport:
    """Check the design of ``scenario``'s IAFC (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The scenario (a user's own, from ``FILE.py:build``, or an example).
    controller : str
        The name of an :class:`~hysfuzz.IAFC` in ``scenario.controllers``.
    grid : int
        Points per input of the grid over the g-basis span on which g is evaluated (>= 2).
    times : int
        Times in [0, T] at which g is evaluated (>= 1; a time-invariant g needs 1).

    Returns
    -------
    DesignReport
    """
    ctrl = scenario.controller(controller)
    if not isinstance(ctrl, IAFC):
        raise ParameterError(f"controller {controller!r} of {scenario.name} is a {type(ctrl).__name__}, not an IAFC: "
                             "the design report is the IAFC's")
    if not isinstance(grid, int) or grid < 2:
        raise ParameterError(f"grid must be an integer >= 2 (got {grid!r})")
    if not isinstance(times, int) or times < 1:
        raise ParameterError(f"times must be a positive integer (got {times!r})")
    plant, hy = scenario.plant, scenario.plant.hysteresis
    n = plant.n
    k = np.asarray(ctrl.k, dtype=float)
    L = companion(k)
    P = np.asarray(ctrl.P, dtype=float)
    poles = error_poles(k)
    Pb = P[:, -1].copy()
    slowest = float(np.min(np.abs(np.real(poles))))
    speeds = {"theta_f": float(ctrl.gamma1), "theta_g": float(ctrl.gamma2) * float(ctrl.c),
              "theta_f_per_e1": float(ctrl.gamma1) * abs(float(Pb[0])), "slowest_pole": slowest}
    checks: dict[str, tuple[bool, str]] = {}
    advice: dict[str, tuple[bool, str]] = {}
    # Assumption 1 on the g-basis span
    pts = _box(ctrl.basis_g, grid)
    ts = np.linspace(0.0, scenario.T, times)
    gfun = plant.g_function.map(pts.shape[0])
    gv = np.concatenate([np.asarray(gfun(pts.T, t)).ravel() for t in ts])
    g_range = (float(np.min(gv)), float(np.max(gv)))
    spans = ", ".join(f"x{i + 1} in [{c[0]:g}, {c[-1]:g}]" for i, c in enumerate(ctrl.basis_g.centres))
    if not np.all(np.isfinite(gv)):
        checks["Assumption 1 (g of one sign)"] = (False, f"g is not finite somewhere on {spans}")
    else:
        checks["Assumption 1 (g of one sign)"] = (
            g_range[0] > 0, f"g in [{g_range[0]:.4g}, {g_range[1]:.4g}] on {spans}, t in [0, {scenario.T:g}] s"
            + ("" if g_range[0] > 0 else ": g must stay > 0"))
    # the hysteresis
    if isinstance(hy, BacklashLike):
        checks["c > B (2)"] = (hy.c > hy.B > 0, f"c = {hy.c:g}, B = {hy.B:g}")
    checks["IAFC c = hysteresis slope"] = (
        bool(np.isclose(ctrl.c, hy.slope, rtol=1e-12)), f"IAFC c = {ctrl.c:g}, model slope {hy.slope:g}")
    checks["IAFC d = Lemma 1 bound"] = (
        bool(np.isclose(ctrl.d, hy.displacement_bound, rtol=1e-12)),
        f"IAFC d = {ctrl.d:g}, (c - B)/alpha = {hy.displacement_bound:g}")
    # the reference inside the bases' spans
    tt = np.linspace(0.0, scenario.T, 2001)
    r = np.atleast_2d(scenario.reference(tt, n - 1))
    for nm, basis in (("basis_f", ctrl.basis_f), ("basis_g", ctrl.basis_g)):
        out = [f"y_m^({i}) in [{r[i].min():.3g}, {r[i].max():.3g}] vs [{c[0]:g}, {c[-1]:g}]"
               for i, c in enumerate(basis.centres) if r[i].min() < c[0] or r[i].max() > c[-1]]
        advice[f"reference inside {nm}"] = (not out, "; ".join(out) if out else "the reference and its "
                                            f"{n - 1} derivative(s) stay inside the centres' span")
    # g-hat(0) against g
    th = np.asarray(ctrl.theta_g0, dtype=float)
    gh = (float(np.min(th)), float(np.max(th)))
    advice["g-hat(0) within the range of g"] = (
        gh[0] > 0 and gh[0] <= g_range[1] * 2 and gh[1] >= g_range[0] / 2,
        f"theta_g(0) in [{gh[0]:.4g}, {gh[1]:.4g}] (g-hat(0) lies in it), g in [{g_range[0]:.4g}, {g_range[1]:.4g}]"
        " (advice: within a factor 2 of g)")
    return DesignReport(scenario=scenario.name, controller=controller, k=k, Lambda=L, P=P,
                        Q=None if ctrl.Q is None else np.asarray(ctrl.Q, dtype=float), poles=poles, Pb=Pb,
                        speeds=speeds, g_range=g_range, checks=checks,
                        advice=advice)
