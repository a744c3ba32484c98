r"""The forced (open-loop) response of a plant (1) with its hysteresis to a logged input u(t).

Two modes, as for the closed loop (:mod:`hysfuzz.simulation.sampled`, :mod:`hysfuzz.simulation.continuous`):

* ``"sampled"`` (default): u is held over each sample (zero-order hold, what a digital controller applies and
  logs). At :math:`t_k` the hysteresis jumps by its exact update over the increment :math:`u_{k-1} \to u_k`
  (for the backlash-like model the closed-form solution of (2), :meth:`hysfuzz.BacklashLike.exact_step`), then
  the plant (1) is integrated over :math:`[t_k, t_{k+1}]` with w held by fixed RK4 steps: one definition with the
  sampled closed loop and the identification (:func:`hysfuzz.simulation.sampled.plant_sample_expressions`).
* ``"continuous"``: u is interpolated linearly between the samples (a first-order hold), and the plant and the
  hysteresis's rate form (for (2): :math:`\dot\omega = \alpha|\dot u|(cu - \omega) + B\dot u`) are integrated
  together by CVODES. The hysteresis state agrees with the sampled mode's at the samples (the models are
  rate-independent and u is monotone between samples in both); the plant sees w varying within a sample instead
  of held, a difference of order the sample time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._validate import finite_scalar, positive_integer
from ..errors import ParameterError, SimulationError
from ..hysteresis import HysteresisModel
from ..plant import Plant
from ..scenario import Scenario
from .sampled import plant_sample_expressions

__all__ = ["OpenLoopResult", "simulate_open_loop", "check_input_log", "OPEN_LOOP_MODES"]

OPEN_LOOP_MODES = ("sampled", "continuous")


@dataclass(frozen=True)
class OpenLoopResult:
    """A forced response: ``t`` (N + 1,), ``u`` (N + 1,), ``x`` (N + 1, n), ``h`` (N + 1, n_h), ``w`` (N + 1,).

    ``x[k]`` and ``h[k]`` are the plant and hysteresis states at :math:`t_k` (the hysteresis state after the
    jump to ``u[k]`` in the sampled mode), ``w[k]`` the hysteresis output at :math:`t_k` (held over the sample
    in the sampled mode), ``y = x[:, 0]`` (1).
    """

    t: np.ndarray
    u: np.ndarray
    x: np.ndarray
    h: np.ndarray
    w: np.ndarray
    mode: str

    @property
    def y(self) -> np.ndarray:
        """The output y = x1 of (1)."""
        return self.x[:, 0]


def check_input_log(t: Any, u: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """``(t, u, Ts)`` of a logged input, or ParameterError naming the rule broken.

    t and u: one-dimensional, of equal length (at least 2), finite; t strictly increasing and evenly sampled
    (every step within 1e-6 of the mean step, relative).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    for nm, a in (("t", t), ("u", u)):
        if a.ndim != 1:
            raise ParameterError(f"{nm} must be a one-dimensional array of samples (got shape {a.shape})")
    if t.size != u.size:
        raise ParameterError(f"t and u must have the same length (got {t.size} and {u.size} samples)")
    if t.size < 2:
        raise ParameterError(f"t must have at least 2 samples (got {t.size})")
    for nm, a in (("t", t), ("u", u)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ParameterError(f"{nm} must be finite (got {a[bad[0]]} at sample {bad[0]}; {bad.size} such samples)")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ParameterError(f"t must be strictly increasing (t[{k + 1}]={t[k + 1]!r} <= t[{k}]={t[k]!r})")
    Ts = float((t[-1] - t[0]) / (t.size - 1))
    dev = np.abs(dt - Ts)
    if np.any(dev > 1e-6 * Ts):
        k = int(np.argmax(dev))
        raise ParameterError(f"t must be evenly sampled (step {k} is {dt[k]:.9g} s, the mean step {Ts:.9g} s; "
                             "resample the log onto an even grid)")
    return t, u, Ts


def _plant_of(obj: Scenario | Plant) -> tuple[Plant, Scenario | None]:
    if isinstance(obj, Scenario):
        return obj.plant, obj
    if isinstance(obj, Plant):
        return obj, None
    raise ParameterError(f"scenario_or_plant must be a Scenario or a Plant (got {type(obj).__name__})")


def simulate_open_loop(
    scenario_or_plant: Scenario | Plant,
    t: Any,
    u: Any,
    x0: Any = None,
    omega0: float | None = None,
    *,
    u0: float | None = None,
    mode: str = "sampled",
    substeps: int = 4,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> OpenLoopResult:
    r"""The forced response of the plant (1) and its hysteresis to the input samples ``u`` at times ``t``.

    Parameters
    ----------
    scenario_or_plant : Scenario or Plant
        The plant (1) and its hysteresis (a Scenario gives its defaults for ``x0``, ``omega0`` and ``u0``).
    t : array_like, shape (N + 1,)
        Sample times (s), strictly increasing and evenly sampled.
    u : array_like, shape (N + 1,)
        The input samples (units of u).
    x0 : array_like, optional
        Plant state at ``t[0]`` (default the scenario's x0, or zero for a plant).
    omega0 : float, optional
        Hysteresis output at rest before ``t[0]`` (default the scenario's omega0, or the model's rest).
    u0 : float, optional
        The input before ``t[0]``, at which the hysteresis is at rest with output ``omega0`` (default the
        scenario's u0, or ``u[0]`` for a plant: no jump at the first sample).
    mode : {"sampled", "continuous"}
        Zero-order hold with the exact hysteresis update, or first-order hold integrated by CVODES (module
        docstring).
    substeps : int
        RK4 steps per sample of the sampled mode.
    rtol : float
        CVODES relative tolerance of the continuous mode.
    atol : float
        CVODES absolute tolerance of the continuous mode.

    Returns
    -------
    OpenLoopResult
        States, y = x1 and w at every sample.
    """
    plant, sc = _plant_of(scenario_or_plant)
    t, u, Ts = check_input_log(t, u)
    if mode not in OPEN_LOOP_MODES:
        raise ParameterError(f"mode must be one of {OPEN_LOOP_MODES} (got {mode!r})")
    substeps = positive_integer("substeps", substeps)
    if plant.has_free_symbols:
        raise ParameterError("the plant has free CasADi symbols (a parametric build); give numbers")
    x0 = plant.check_state(np.zeros(plant.n) if x0 is None and sc is None else (sc.x0 if x0 is None else x0))
    if u0 is None:
        u0 = sc.u0 if sc is not None else float(u[0])
    u0 = finite_scalar("u0", u0)
    if omega0 is None and sc is not None:
        omega0 = sc.omega0
    hy = plant.hysteresis
    h0 = np.asarray(hy.initial_state(u0, None if omega0 is None else finite_scalar("omega0", omega0)), dtype=float)
    if mode == "sampled":
        x, h, w = _sampled(plant, hy, Ts, int(substeps), t, u, x0, h0, u0)
    else:
        x, h, w = _continuous(plant, hy, Ts, t, u, x0, h0, u0, rtol, atol)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(w))):
        k = int(np.flatnonzero(~np.all(np.isfinite(np.column_stack([x, w])), axis=1))[0])
        raise SimulationError(f"the forced response is not finite from t={t[k]:g} s on (the plant diverges)")
    return OpenLoopResult(t=t, u=u, x=x, h=h, w=w, mode=mode)


def sample_function(plant: Plant, hy: HysteresisModel, Ts: float, substeps: int, p: Any = None) -> ca.Function:
    """``(s, [u_prev; u], t[, p]) -> (s_next, w)`` of the sampled mode, s = [x; h] (``p``: free symbols)."""
    x, h = ca.SX.sym("x", plant.n), ca.SX.sym("h", hy.n_states)
    up, uk, tk = ca.SX.sym("u_prev"), ca.SX.sym("u"), ca.SX.sym("t")
    xk, hn, w = plant_sample_expressions(plant, hy, Ts, substeps, x, h, up, uk, tk)
    ins = [ca.vertcat(x, h), ca.vertcat(up, uk), tk] + ([p] if p is not None else [])
    return ca.Function("open_loop_sample", ins, [ca.densify(ca.vertcat(xk, hn)), ca.densify(ca.SX(w))])


def _sampled(plant, hy, Ts, M, t, u, x0, h0, u0):
    N = t.size - 1
    fn = sample_function(plant, hy, Ts, M)
    U = np.vstack([np.concatenate(([u0], u[:-1])), u])  # (u_prev, u) of every sample
    S0 = np.concatenate([x0, h0])
    S, W = fn.mapaccum(N + 1)(S0, U, t.reshape(1, -1))
    S = np.asarray(S, dtype=float)
    W = np.asarray(W, dtype=float).ravel()
    n = plant.n
    # S[:, k] is the state at t_{k+1} (plant) and after the jump to u_k (hysteresis)
    x = np.vstack([x0, S[:n, :-1].T])
    h = S[n:, :].T
    return x, h.reshape(N + 1, hy.n_states), W


def _continuous(plant, hy, Ts, t, u, x0, h0, u0, rtol, atol):
    if abs(u[0] - u0) > 0:
        raise ParameterError(f"the continuous mode needs u0 = u[0] (got u0={u0:g}, u[0]={u[0]:g}): a linear "
                             "interpolation cannot jump at the first sample")
    n, nh = plant.n, hy.n_states
    x, h = ca.SX.sym("x", n), ca.SX.sym("h", nh)
    tau, uk, du, tk = ca.SX.sym("tau"), ca.SX.sym("u_k"), ca.SX.sym("du"), ca.SX.sym("t_k")
    ua, rate = uk + du * tau / Ts, du / Ts
    w = hy.output(ua, h)
    ode = ca.vertcat(plant.rhs(x, w, tk + tau), hy.state_rate(ua, rate, h))
    dae = {"x": ca.vertcat(x, h), "p": ca.vertcat(uk, du, tk), "t": tau, "ode": ode}
    integ = ca.integrator("open_loop_cvodes", "cvodes", dae, 0.0, Ts, {"abstol": atol, "reltol": rtol})
    N = t.size - 1
    P = np.vstack([u[:-1], np.diff(u), t[:-1]])
    S = np.asarray(integ.mapaccum(N)(x0=np.concatenate([x0, h0]), p=P)["xf"], dtype=float)
    S = np.hstack([np.concatenate([x0, h0]).reshape(-1, 1), S])
    xs, hs = S[:n].T, S[n:].T
    u_s, h_s = ca.SX.sym("u_s"), ca.SX.sym("h_s", nh)
    wf = ca.Function("w", [u_s, h_s], [ca.densify(ca.SX(hy.output(u_s, h_s)))])
    W = np.asarray(wf.map(N + 1)(u.reshape(1, -1), hs.T), dtype=float).ravel()
    return xs, hs.reshape(N + 1, nh), W
