r"""Control effort of a run's input u: reversals, total variation, rate, time at the bound, chattering.

A tracking error says nothing of what it cost: a command that switches between the bounds at the sample rate can
track better than a smooth one, and no actuator follows it. These measures of the input u on the output grid
stand beside every mean square error (34) of the project (:meth:`SimulationResult.metrics`, ``hysfuzz run
--json``, the reproduce tables, the ranking study); each is defined once, here.

With the grid :math:`t_0 < \dots < t_{N-1}`, :math:`\Delta u_k = u_{k+1} - u_k`, :math:`\Delta t_k = t_{k+1} -
t_k` and the span :math:`T = t_{N-1} - t_0`:

- :func:`reversals`: sign changes of :math:`\Delta u_k` beyond numerical noise (count);
- ``reversals_per_s``: :func:`reversals` / T (1/s);
- ``tv_u``: the total variation :math:`\sum_k |\Delta u_k|` (units of u);
- ``rms_du``: :math:`\sqrt{\frac1T\sum_k (\Delta u_k/\Delta t_k)^2\,\Delta t_k}`, the RMS of du/dt of the
  piecewise-linear u through the samples (units of u per s; in sampled mode each step of the held value over one
  sample time);
- ``time_at_bound``: :math:`\frac1T\sum_{k:\,|u_k| \ge (1 - \epsilon_b)\,u_{max}} \Delta t_k`, the fraction of
  the span with u at the saturation u_max (each sample's value held over the interval after it, which is what the
  sampled mode's zero-order hold does), :math:`\epsilon_b` = :data:`AT_BOUND_REL_TOL`; None without a bound
  (u_max infinite or not given): there is no bound to be at;
- ``mean_u2``: :math:`\frac1N\sum_k u_k^2`, the mean of u^2 over the grid points, as the MSE (34) averages e^2
  (units of u^2);
- ``chattering``: :func:`is_chattering`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["reversals", "effort", "is_chattering", "chattering_rate", "REVERSAL_REL_TOL", "AT_BOUND_REL_TOL",
           "CHATTER_FRACTION", "EFFORT_KEYS", "chattering_note"]

#: increments of u at or below this fraction of max |u| count as "not moving" in :func:`reversals`
REVERSAL_REL_TOL = 1e-9

#: |u| within this fraction of u_max counts as at the bound (``time_at_bound``). The sampled mode's clamp holds
#: u_max exactly; the continuous mode's actuator state approaches a clamped target as a first-order lag of time
#: constant tau and comes within 0.1 % of it about 7 tau (7 ms at the default tau = 1 ms) after reaching it.
AT_BOUND_REL_TOL = 1e-3

#: a run chatters when u reverses on more than this fraction of its grid intervals on average
#: (:func:`is_chattering`; the derivation is on the page ``docs/limits.md#chattering``)
CHATTER_FRACTION = 0.1

#: the keys :func:`effort` returns, in order
EFFORT_KEYS = ("tv_u", "reversals_per_s", "rms_du", "time_at_bound", "mean_u2", "chattering")


def reversals(u: Any, *, rel_tol: float = REVERSAL_REL_TOL, abs_tol: float = 1e-12) -> int:
    """Number of reversals of the input u: sign changes of its increments beyond numerical noise.

    The increments :math:`\\Delta u_k = u_{k+1} - u_k` on the output grid with
    :math:`|\\Delta u_k| \\le \\max(\\text{abs\\_tol},\\ \\text{rel\\_tol}\\,\\max|u|)` are dropped (u not
    moving: a held or saturated input, or rounding of a constant); a reversal is a sign change between two
    consecutive remaining increments. The threshold is far below any motion the hysteresis responds to
    (1e-9 of the input's range) and far above rounding of u (1e-16 relative), so the count does not depend on
    it within those decades. Use the same grid for both modes (the default 1 ms output grid). A switch from one
    bound to the other and back counts as it should: the flat samples at the bound are dropped, the two swings
    remain.

    Parameters
    ----------
    u : array_like
        The input on a grid (e.g. ``SimulationResult.u``), units of u.
    rel_tol : float
        The noise threshold relative to max |u|.
    abs_tol : float
        The absolute noise threshold, in units of u.

    Returns
    -------
    int
    """
    u = np.asarray(u, dtype=float)
    if u.size < 3:
        return 0
    du = np.diff(u)
    thr = max(float(abs_tol), float(rel_tol) * float(np.max(np.abs(u))))
    sg = np.sign(du[np.abs(du) > thr])
    return int(np.count_nonzero(sg[1:] != sg[:-1]))


def chattering_rate(t: Any) -> float:
    """The reversal rate above which a run on the grid ``t`` chatters: :data:`CHATTER_FRACTION` / mean step (1/s).

    On a grid of step dt, u can reverse at most once per interval, 1/dt times per second; the threshold is a tenth
    of that (100 per s on the default 1 ms grid).
    """
    t = np.asarray(t, dtype=float)
    span = float(t[-1] - t[0])
    return CHATTER_FRACTION * (t.size - 1) / span


def is_chattering(reversals_per_s: float | None, t: Any) -> bool | None:
    """Whether u chatters: it reverses more often than :func:`chattering_rate` of the grid ``t`` (None: unknown).

    The rule covers a command that alternates at the bound: each swing from one bound to the other is an increment
    :func:`reversals` keeps (the flat samples at the bound are dropped), so a bang-bang between the bounds at the
    sample rate reverses once per swing and is caught by the same rate.
    """
    if reversals_per_s is None or not math.isfinite(reversals_per_s):
        return None
    return bool(reversals_per_s > chattering_rate(t))


def effort(t: Any, u: Any, u_max: float | None = None) -> dict[str, float | bool | None]:
    """The effort measures of the input ``u`` on the grid ``t`` (the keys :data:`EFFORT_KEYS`, module docstring).

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing grid (s), N >= 2.
    u : array_like, shape (N,)
        The input on it (units of u).
    u_max : float, optional
        The saturation |u| <= u_max (units of u); None or inf: no bound (``time_at_bound`` is None).

    Returns
    -------
    dict
        ``tv_u``, ``reversals_per_s``, ``rms_du``, ``time_at_bound``, ``mean_u2``, ``chattering``; a non-finite
        number is None (a diverged input).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if t.ndim != 1 or t.shape != u.shape or t.size < 2:
        raise ValueError(f"t and u must be vectors of one length >= 2 (got shapes {t.shape} and {u.shape})")
    dt, du = np.diff(t), np.diff(u)
    span = float(t[-1] - t[0])
    rate = reversals(u) / span
    out: dict[str, Any] = {
        "tv_u": float(np.sum(np.abs(du))),
        "reversals_per_s": rate,
        "rms_du": float(np.sqrt(np.sum(du**2 / dt) / span)),
        "time_at_bound": None,
        "mean_u2": float(np.mean(u**2)),
    }
    if u_max is not None and math.isfinite(u_max):
        at = np.abs(u[:-1]) >= (1.0 - AT_BOUND_REL_TOL) * float(u_max)
        out["time_at_bound"] = float(np.sum(dt[at]) / span)
    for k, v in out.items():
        out[k] = v if v is None or math.isfinite(v) else None
    out["chattering"] = is_chattering(out["reversals_per_s"], t) if np.all(np.isfinite(u)) else None
    return out


def chattering_note(t: Any, reversals_per_s: float, time_at_bound: float | None = None,
                    u_max: float | None = None) -> str:
    """The one-line warning of a chattering run (``hysfuzz run`` prints it as a ``note:`` on stderr)."""
    t = np.asarray(t, dtype=float)
    step = float(t[-1] - t[0]) / (t.size - 1)
    txt = (f"chattering: u reverses {reversals_per_s:.4g} times per s, more than {chattering_rate(t):.4g} per s "
           f"({CHATTER_FRACTION:g} of the {step * 1e3:.4g} ms grid's rate; docs/limits.md#chattering)")
    if time_at_bound and u_max is not None:
        txt += f", {100 * time_at_bound:.1f} % of the time at the bound |u| = {u_max:g}"
    return txt + ": no actuator follows such a command, and its MSE is not a fair comparison"
