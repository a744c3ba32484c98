r"""Output-error identification of the plant (1) and its hysteresis from a log, by multiple shooting and IPOPT.

The model
---------
The log's input is held over each sample (zero-order hold). The predicted output is the sampled forced response
of :func:`hysfuzz.simulate_open_loop`: with :math:`s_k = (x_k, h_k)`,

.. math:: h_k^+ = \mathrm{step}_\theta(u_{k-1}, u_k, h_k), \qquad
          x_{k+1} = \Phi_\theta(x_k, w(u_k, h_k^+), t_k), \qquad \hat y_k = x_{k,1},

the exact hysteresis update (for (2) its closed-form solution over a monotone increment) and RK4 steps of (1)
with w held, and the unknowns :math:`\theta` (named parameters of the scenario, x0[i], omega0).

The estimator
-------------
:math:`\hat\theta = \arg\min \tfrac12 \sum_k \bigl((y_k - \hat y_k(\theta))/\sigma\bigr)^2` over the
estimation segment (the first ``1 - validation`` of the log), subject to the hysteresis model's constraints
(:meth:`hysfuzz.HysteresisModel.constraints`; c > B > 0, alpha > 0 for (2)). It is solved by **multiple
shooting** (Bock and Plitt 1984): the segment is cut into intervals of K samples whose initial states
:math:`s_j` are free variables, with continuity constraints :math:`s_{j+1} = F^K_\theta(s_j)`; IPOPT
(``casadi.nlpsol``) solves the NLP with the **Gauss-Newton Hessian** :math:`J_r^T J_r` of the residuals (the
curvature of the constraints is left out, exact at a zero-residual fit). sigma is a noise estimate from the
data (the standard deviation of the second difference of y over sqrt 6), so the cost is about N/2 at the
optimum; the unknowns are scaled by their start values, the node states by their range.

The statistics
--------------
With :math:`J = \partial \hat y / \partial\theta` of the single-shooting prediction at :math:`\hat\theta`,
:math:`\hat\sigma^2 = \sum r_k^2 / (m - p)` and :math:`\mathrm{Cov}\,\hat\theta = \hat\sigma^2 (J^T J)^{-1}`
(Ljung, *System Identification*, 2nd ed., 1999, (9.11)-(9.14)): standard errors and correlations. The fit is
:math:`\mathrm{NRMSE} = \lVert y - \hat y\rVert / \lVert y - \bar y\rVert` (0 perfect) on the estimation and
the validation segments, both simulated from t0 with the estimates; residual whiteness by the Ljung-Box test
(Ljung and Box 1978) at the 5 % level.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy import stats

from .._cache import BoundedCache
from .._validate import positive_integer
from ..errors import IdentificationError, ParameterError
from ..scenario import Scenario
from ..simulation.open_loop import sample_function
from .data import LogData, as_log
from .unknowns import Source, Unknowns, as_source, identified_scenario, resolve, rest_state, symbolic_model

__all__ = ["identify", "IdentificationResult", "ljung_box", "nrmse"]

#: relative condition of the column-scaled Jacobian below which the unknowns cannot be told apart
RANK_TOL = 1e-7
#: IPOPT statuses taken as converged
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_SOLVERS = BoundedCache(8)


def nrmse(y: np.ndarray, y_hat: np.ndarray) -> float:
    r""":math:`\lVert y - \hat y\rVert / \lVert y - \bar y\rVert` (0: a perfect fit; 1: no better than the mean)."""
    y, y_hat = np.asarray(y, dtype=float), np.asarray(y_hat, dtype=float)
    den = float(np.linalg.norm(y - y.mean()))
    return float(np.linalg.norm(y - y_hat) / den) if den > 0 else float("inf")


def ljung_box(r: np.ndarray, lags: int | None = None, level: float = 0.05) -> dict[str, Any]:
    r"""Ljung-Box test of whiteness: :math:`Q = n(n+2)\sum_{k=1}^{m} \hat\rho_k^2/(n-k)`, compared with
    :math:`\chi^2_m` (Ljung and Box, *Biometrika* 65 (1978) 297-303).

    Returns ``{"test", "lags", "Q", "p_value", "white", "inside_95"}`` with ``white`` True when the p-value is
    at least ``level``, and ``inside_95`` the fraction of the m autocorrelations inside :math:`\pm1.96/\sqrt n`.
    """
    r = np.asarray(r, dtype=float) - np.mean(r)
    n = r.size
    m = int(lags) if lags is not None else int(min(20, max(1, n // 5)))
    c0 = float(r @ r)
    rho = np.array([float(r[:-k] @ r[k:]) / c0 for k in range(1, m + 1)]) if c0 > 0 else np.zeros(m)
    Q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, m + 1))))
    p = float(stats.chi2.sf(Q, m))
    return {"test": "Ljung-Box", "lags": m, "Q": Q, "p_value": p, "white": bool(p >= level),
            "inside_95": float(np.mean(np.abs(rho) <= 1.96 / np.sqrt(n)))}


def _noise_scale(y: np.ndarray) -> float:
    """sigma of white noise on a smooth signal: std of the second difference / sqrt(6) (floored)."""
    s = float(np.std(np.diff(y, 2)) / np.sqrt(6.0))
    return max(s, 1e-9 * max(float(np.ptp(y)), 1e-300))


@dataclass
class IdentificationResult:
    """What :func:`identify` found.

    Attributes
    ----------
    names : list of str
        The unknowns, in order.
    estimates, std_errors : dict of str to float
        The estimates and their standard errors (Gauss-Newton covariance scaled by the residual variance).
    covariance, correlation : numpy.ndarray
        The covariance of the estimates and its correlation matrix (in the order of ``names``).
    nrmse, nrmse_validation : float
        The fit on the estimation segment and on the held-out validation segment (None without one).
    whiteness : dict
        The Ljung-Box test of the estimation residuals (:func:`ljung_box`).
    status : str
        IPOPT's return status; ``iterations`` its iteration count.
    scenario : Scenario
        The scenario with the estimates (:func:`hysfuzz.identification.identified_scenario`).
    t, u, y, y_sim, w_sim : numpy.ndarray
        The log and the simulated output and hysteresis output with the estimates (whole log, from t0).
    n_estimation : int
        Samples of the estimation segment (the rest is validation).
    notes : list of str
        What the report should say (a non-white residual, a poor validation fit).
    """

    names: list[str]
    estimates: dict[str, float]
    std_errors: dict[str, float]
    covariance: np.ndarray
    correlation: np.ndarray
    nrmse: float
    nrmse_validation: float | None
    whiteness: dict[str, Any]
    status: str
    iterations: int
    scenario: Scenario
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    y_sim: np.ndarray
    w_sim: np.ndarray
    n_estimation: int
    start: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    source: str | None = None

    def interval(self, name: str, z: float = 1.959963984540054) -> tuple[float, float]:
        """The (default 95 %) normal-theory interval of one estimate."""
        e, s = self.estimates[name], self.std_errors[name]
        return e - z * s, e + z * s

    def report(self) -> dict[str, Any]:
        """The content of ``report.json``: estimates, std_errors, correlation, nrmse, nrmse_validation, status,
        and the whiteness test, start values, iterations, sample counts and notes."""
        return {
            "estimates": dict(self.estimates), "std_errors": dict(self.std_errors),
            "correlation": {a: {b: float(self.correlation[i, j]) for j, b in enumerate(self.names)}
                            for i, a in enumerate(self.names)},
            "nrmse": self.nrmse, "nrmse_validation": self.nrmse_validation, "status": self.status,
            "iterations": self.iterations, "whiteness": dict(self.whiteness), "start": dict(self.start),
            "samples": {"estimation": self.n_estimation, "validation": int(self.t.size - self.n_estimation)},
            "scenario": self.source, "notes": list(self.notes),
        }

    def lines(self) -> list[str]:
        """The table of estimates with standard errors, the fits and the whiteness verdict."""
        w = max(len(n) for n in self.names)
        out = [f"{'parameter':<{w}}  {'estimate':>14}  {'std error':>11}  {'start':>12}"]
        for n in self.names:
            out.append(f"{n:<{w}}  {self.estimates[n]:>14.8g}  {self.std_errors[n]:>11.3g}  {self.start[n]:>12.6g}")
        val = "n/a" if self.nrmse_validation is None else f"{self.nrmse_validation:.4g}"
        out.append(f"NRMSE {self.nrmse:.4g} (estimation), {val} (validation); IPOPT {self.status}, "
                   f"{self.iterations} iterations")
        wt = self.whiteness
        out.append(f"residual {'white' if wt['white'] else 'NOT white'}: Ljung-Box Q={wt['Q']:.4g}, "
                   f"{wt['lags']} lags, p={wt['p_value']:.3g}")
        out.extend(f"note: {n}" for n in self.notes)
        return out

    def __str__(self) -> str:
        return "\n".join(self.lines())


class _Problem:
    """The model of one identification: the sample Function in the unknowns and the simulations built on it."""

    def __init__(self, src: Source, unk: Unknowns, log: LogData, substeps: int) -> None:
        self.unk = unk
        n_p = len(unk.names)
        p = ca.SX.sym("theta", n_p)
        plant, hy, x0, omega0 = symbolic_model(src, unk, p)
        u0 = src.scenario.u0
        h0 = rest_state(hy, u0, omega0, "omega0" in unk.names)
        self.n, self.nh = plant.n, hy.n_states
        self.ns = self.n + self.nh
        try:
            self.step = sample_function(plant, hy, log.Ts, substeps, p)
        except (RuntimeError, TypeError, NotImplementedError):  # a formula branches on the value
            raise ParameterError(f"cannot identify {', '.join(unk.hysteresis_names) or 'these unknowns'}: "
                                 f"{type(hy).__name__}'s update branches on their values (it needs numbers)"
                                 ) from None
        # every symbol in the model must be an unknown (a parametric builder may leave other free symbols)
        free = [str(s) for s in self.step.free_sx()]
        if free:
            raise ParameterError(f"the model has free CasADi symbols other than the unknowns: {free}")
        self.s0 = ca.Function("s0", [p], [ca.densify(ca.vertcat(x0, ca.SX(h0)))])
        # the template's parameters hold the unknowns' symbols (HysteresisModel.parametric)
        cons = [(rule, ca.SX(e)) for rule, e in hy.constraints(dict(hy.parameters))]
        cons = [(rule, e) for rule, e in cons if ca.depends_on(e, p)]
        self.rules = [rule for rule, _ in cons]
        self.cons = ca.Function("constraints", [p], [ca.vertcat(*[e for _, e in cons]) if cons else ca.SX(0, 1)])
        self.U = np.vstack([np.concatenate(([u0], log.u[:-1])), log.u])
        self.tt = log.t.reshape(1, -1)
        self.measured = [0, *sorted(log.states)]

    def simulate(self, theta: np.ndarray, N: int) -> np.ndarray:
        """States s_0 .. s_N (ns x (N + 1)) of the sampled forced response at ``theta``."""
        S0 = np.asarray(self.s0(theta), dtype=float).ravel()
        S, _ = self.step.mapaccum(N)(S0, self.U[:, :N], self.tt[:, :N], theta)
        return np.hstack([S0.reshape(-1, 1), np.asarray(S, dtype=float)])

    def hysteresis_output(self, theta: np.ndarray, N: int) -> np.ndarray:
        """w_0 .. w_N at ``theta``."""
        S0 = np.asarray(self.s0(theta), dtype=float).ravel()
        _, W = self.step.mapaccum(N + 1)(S0, self.U[:, : N + 1], self.tt[:, : N + 1], theta)
        return np.asarray(W, dtype=float).ravel()

    def jacobian(self, N: int) -> ca.Function:
        """theta -> (measured predictions at samples 0..N stacked by state, their Jacobian in theta)."""
        th = ca.MX.sym("theta", len(self.unk.names))
        S0 = self.s0(th)
        S, _ = self.step.mapaccum(N)(S0, ca.DM(self.U[:, :N]), ca.DM(self.tt[:, :N]), th)
        S = ca.horzcat(S0, S)
        Y = ca.vertcat(*[S[i, :].T for i in self.measured])
        return ca.Function("prediction_jacobian", [th], [Y, ca.jacobian(Y, th)])


def _measured(log: LogData, measured: list[int], N: int) -> list[np.ndarray]:
    return [log.y[: N + 1] if i == 0 else log.states[i][: N + 1] for i in measured]


def _rank_check(J: np.ndarray, unk: Unknowns, scale: np.ndarray, where: str) -> None:
    """Refuse when the column-scaled Jacobian is rank-deficient, naming the unknowns that cannot be told apart."""
    Js = J * scale
    norms = np.linalg.norm(Js, axis=0)
    dead = [unk.names[i] for i in np.flatnonzero(norms <= 1e-12 * max(norms.max(), 1e-300))]
    if dead:
        raise ParameterError(f"cannot identify {', '.join(dead)}: the output does not depend on "
                             f"{'it' if len(dead) == 1 else 'them'} {where} (zero column of the Jacobian)")
    Jn = Js / norms
    _, s, Vt = np.linalg.svd(Jn, full_matrices=False)
    if s[-1] < RANK_TOL * s[0]:
        v = Vt[-1] / norms  # the direction that leaves y unchanged, in relative changes of the unknowns
        tied = [unk.names[i] for i in np.flatnonzero(np.abs(v) >= 0.2 * np.abs(v).max())]
        raise ParameterError(f"cannot tell {', '.join(tied)} apart {where}: the Jacobian of the output is "
                             f"rank-deficient (condition {s[0] / s[-1]:.3g}); fix one of them or excite the "
                             "system differently")


def identify(
    data: Any,
    scenario: Any,
    params: Sequence[str],
    *,
    validation: float = 0.3,
    interval: int = 50,
    substeps: int = 4,
    max_iter: int = 200,
    tol: float = 1e-8,
) -> IdentificationResult:
    r"""Estimate the named parameters of a scenario from a logged experiment (module docstring: the method).

    Parameters
    ----------
    data : mapping, LogData or path
        The log: ``t`` (s, evenly sampled), ``u`` (held over each sample), ``y`` (= x1) and optionally measured
        states ``x2``, ... (:func:`hysfuzz.identification.as_log` checks it).
    scenario : str, Scenario or callable
        ``example1`` .. ``example3``, ``FILE.py:FUNCTION``, a builder function or a Scenario: the model, and the
        start values of the unknowns.
    params : list of str
        The unknowns: builder keywords (``a`` or ``plant.a``; the names ``hysfuzz sweep`` accepts), the
        hysteresis's parameters (``alpha``, ``B``, ``c``), ``x0[i]``, ``omega0``.
    validation : float
        Fraction of the log at its end held out for validation, in [0, 0.9].
    interval : int
        Samples per shooting interval (K).
    substeps : int
        RK4 steps per sample of the model.
    max_iter : int
        IPOPT's iteration limit.
    tol : float
        IPOPT's tolerance.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ParameterError
        Bad data, unknown names, or unknowns that cannot be told apart (before IPOPT runs).
    IdentificationError
        IPOPT did not converge (its status and the iterate reached), or the estimates are not a valid model.

    Notes
    -----
    An estimate on one of the model's constraints (c > B for Bouc-Wen data fitted as backlash-like: a
    clockwise loop) is returned with a note and without standard errors (NaN).
    """
    log = as_log(data)
    if isinstance(validation, bool) or not isinstance(validation, (int, float)) or not 0 <= validation <= 0.9:
        raise ParameterError(f"validation must be a fraction in [0, 0.9] (got {validation!r})")
    interval, substeps, max_iter = (positive_integer(nm, v) for nm, v in
                                    (("interval", interval), ("substeps", substeps), ("max_iter", max_iter)))
    src = as_source(scenario)
    unk = resolve(src, list(params))
    if log.reversals == 0 and unk.hysteresis_names:
        raise ParameterError(f"u never reverses: {', '.join(unk.hysteresis_names)} are not excited (the hysteresis "
                             "loop is never traced, one branch from an assumed rest is all the data show); log an "
                             "input that reverses, e.g. hysfuzz.excitation.multisine")
    prob = _Problem(src, unk, log, int(substeps))
    N = log.N - 1
    Ne = int(round((1.0 - validation) * N))
    K = int(min(interval, max(1, Ne // 2)))
    nint = Ne // K
    Ne = nint * K
    if Ne < len(unk.names) + 2:
        raise ParameterError(f"the estimation segment has {Ne} samples, too few for {len(unk.names)} unknowns")
    theta0 = unk.start.copy()
    scale = np.where(theta0 != 0, np.abs(theta0), 1.0)
    meas = _measured(log, prob.measured, Ne)
    sig = np.array([_noise_scale(m) for m in meas])
    # before any work: the model must respond to every unknown, and tell them apart, at the start values
    jac = prob.jacobian(Ne)
    Y0, J0 = (np.asarray(a, dtype=float) for a in jac(theta0))
    if not np.all(np.isfinite(Y0)) or not np.all(np.isfinite(J0)):
        raise ParameterError("the model's response at the start values is not finite over the log (it diverges); "
                             "give start values closer to the system's")
    _rank_check(J0, unk, scale, "at the start values")
    S_init = prob.simulate(theta0, Ne)
    solver = _solver(prob, K, nint, scale, S_init, int(max_iter), float(tol))
    nodes0 = S_init[:, K:Ne:K] / solver.sscale[:, None]
    V0 = np.concatenate([theta0 / scale, nodes0.ravel(order="F")])
    pdata = np.concatenate([np.concatenate(meas), 1.0 / np.repeat(sig, Ne + 1)])
    ng_c = (nint - 1) * prob.ns
    n_con = len(prob.rules)
    sol = solver.nlp(x0=V0, p=pdata, lbg=np.concatenate([np.zeros(ng_c), np.zeros(n_con)]),
                     ubg=np.concatenate([np.zeros(ng_c), np.full(n_con, np.inf)]))
    st = solver.nlp.stats()
    status = str(st.get("return_status", "unknown"))
    theta = np.asarray(sol["x"], dtype=float).ravel()[: len(unk.names)] * scale
    iters = int(st.get("iter_count", -1))
    reached = ", ".join(f"{n}={v:.6g}" for n, v in zip(unk.names, theta, strict=True))
    if status not in _CONVERGED or not np.all(np.isfinite(theta)):
        raise IdentificationError(f"IPOPT did not converge: {status} after {iters} iterations; the iterate reached: "
                                  f"{reached}; try other start values, a longer log or a richer input")
    cons = np.asarray(prob.cons(theta), dtype=float).ravel()
    active = [rule for rule, g in zip(prob.rules, cons, strict=True)
              if g <= 1e-6 * max(1.0, float(np.max(np.abs(theta))))]
    notes = []
    n_p = len(unk.names)
    if active:
        # the normal theory does not hold on a bound: no standard errors (NaN, null in the report), said so
        notes.append(f"the estimate lies on the constraint {', '.join(active)} ({reached}): the data favour values "
                     f"outside {type(src.scenario.plant.hysteresis).__name__}'s physics (a loop that runs the other "
                     "way, or none: the wrong hysteresis model?); standard errors are not given")
        cov = np.full((n_p, n_p), np.nan)
    else:
        Y, J = (np.asarray(a, dtype=float) for a in jac(theta))
        _rank_check(J, unk, scale, "at the estimate")
        wts = np.repeat(1.0 / sig, Ne + 1)
        r = (np.concatenate(meas) - Y.ravel()) * wts
        Jw = J * wts[:, None]
        s2 = float(r @ r) / (r.size - n_p)
        cov = s2 * np.linalg.inv(Jw.T @ Jw)
    se = np.sqrt(np.diag(cov))
    corr = cov / np.outer(se, se)
    estimates = {n: float(v) for n, v in zip(unk.names, theta, strict=True)}
    try:
        sc_id = identified_scenario(scenario, estimates)
    except ParameterError as exc:
        raise IdentificationError(f"the estimates are not a valid scenario ({reached}): {exc}") from None
    S_all = prob.simulate(theta, N)
    y_sim = S_all[0]
    w_sim = prob.hysteresis_output(theta, N)
    fit = nrmse(log.y[: Ne + 1], y_sim[: Ne + 1])
    fit_val = nrmse(log.y[Ne + 1 :], y_sim[Ne + 1 :]) if N - Ne >= 2 else None
    white = ljung_box(log.y[: Ne + 1] - y_sim[: Ne + 1])
    if not white["white"]:
        notes.append(f"the residual is not white (Ljung-Box p = {white['p_value']:.3g} < 0.05): the model misses "
                     "structure in the data (another hysteresis model or plant structure?); the standard errors "
                     "assume white residuals and are then too small")
    if fit_val is not None and fit_val > 2.0 * fit and fit_val - fit > 0.01:
        notes.append(f"the validation fit ({fit_val:.3g}) is much worse than the estimation fit ({fit:.3g}): the "
                     "model does not generalise beyond the estimation segment")
    return IdentificationResult(
        names=list(unk.names), estimates=estimates,
        std_errors={n: float(v) for n, v in zip(unk.names, se, strict=True)},
        covariance=cov, correlation=corr, nrmse=fit, nrmse_validation=fit_val, whiteness=white, status=status,
        iterations=iters, scenario=sc_id, t=log.t, u=log.u, y=log.y, y_sim=y_sim, w_sim=w_sim, n_estimation=Ne + 1,
        start={n: float(v) for n, v in zip(unk.names, unk.start, strict=True)}, notes=notes,
        source=src.spec if src.spec is not None else src.scenario.name,
    )


@dataclass
class _Solver:
    nlp: Any
    sscale: np.ndarray


def _solver(prob: _Problem, K: int, nint: int, scale: np.ndarray, S_init: np.ndarray, max_iter: int,
            tol: float) -> _Solver:
    """The multiple-shooting NLP with the Gauss-Newton Hessian (cached by the model's serialisation)."""
    sscale = np.maximum(np.max(np.abs(S_init), axis=1), 1e-3 * max(float(np.max(np.abs(S_init))), 1e-12))
    sscale = 2.0 ** np.round(np.log2(sscale))  # powers of two: the key does not move with noise in S_init
    key = (prob.step.serialize(), prob.s0.serialize(), prob.cons.serialize(), K, nint, tuple(scale),
           tuple(sscale), tuple(prob.measured), max_iter, tol, prob.U.tobytes(), prob.tt.tobytes())
    hit, val = _SOLVERS.lookup(key)
    if hit:
        return val
    n_p, ns, Ne = len(scale), prob.ns, K * nint
    th = ca.MX.sym("theta_scaled", n_p)
    Z = ca.MX.sym("nodes", ns, nint - 1)
    pdata = ca.MX.sym("data", 2 * len(prob.measured) * (Ne + 1))
    theta = th * ca.DM(scale)
    S0 = prob.s0(theta)
    starts = ca.horzcat(S0, Z * ca.DM(np.repeat(sscale.reshape(-1, 1), nint - 1, axis=1)))
    Fi = prob.step.mapaccum(K).expand()
    Fm = Fi.map(nint, "thread", 2)
    Sall, _ = Fm(starts, ca.DM(prob.U[:, :Ne]), ca.DM(prob.tt[:, :Ne]), ca.repmat(theta, 1, nint))
    ends = Sall[:, K - 1 :: K]
    g_cont = ca.vec((ends[:, : nint - 1] - starts[:, 1:]) / ca.DM(np.repeat(sscale.reshape(-1, 1), nint - 1, 1)))
    S = ca.horzcat(S0, Sall)
    Yhat = ca.vertcat(*[S[i, :].T for i in prob.measured])
    m = Yhat.shape[0]
    r = (pdata[:m] - Yhat) * pdata[m:]
    V = ca.vertcat(th, ca.vec(Z))
    g = ca.vertcat(g_cont, prob.cons(theta))
    f = 0.5 * ca.sumsqr(r)
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    Jr = ca.jacobian(r, V)
    H = ca.triu(lf * ca.mtimes(Jr.T, Jr))
    hess = ca.Function("nlp_hess_l", [V, pdata, lf, lg], [H], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": max_iter,
            "ipopt.tol": tol, "ipopt.acceptable_tol": 1e-6, "hess_lag": hess}
    nlp = ca.nlpsol("identify", "ipopt", {"x": V, "p": pdata, "f": f, "g": g}, opts)
    out = _Solver(nlp, sscale)
    _SOLVERS.store(key, out)
    return out
