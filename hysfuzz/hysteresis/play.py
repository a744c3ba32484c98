r"""Play (backlash) operators and the Prandtl-Ishlinskii model built from them.

The play operator :math:`y = F_r[u]` with threshold :math:`r \ge 0` (Krasnosel'skii and Pokrovskii,
*Systems with Hysteresis*, 1989; Brokate and Sprekels, *Hysteresis and Phase Transitions*, 1996, sec. 2.3) is,
over a monotone piece of input from :math:`u_k` to :math:`u_{k+1}`, exactly

.. math:: y_{k+1} = \max\bigl(u_{k+1} - r,\ \min(u_{k+1} + r,\ y_k)\bigr)

(:func:`play_step`): rate-independent and exact for any sampling of a piecewise-monotone input. In continuous
time :math:`\dot y = \dot u` while the play is at a boundary, :math:`|u - y| \ge r`, and the input moves
outward, and :math:`\dot y = 0` otherwise (:func:`play_rate`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._symbolic import is_symbolic, ops
from .._validate import finite_scalar, finite_vector
from ..errors import ParameterError
from .base import HysteresisModel

__all__ = ["play_step", "play_rate", "Backlash", "PrandtlIshlinskii", "BOUNDARY_TOL"]

#: Continuous-time play: the play counts as at its boundary when |u - y| >= r - BOUNDARY_TOL (units of u), so
#: that integration error of order the solver tolerance cannot leave it stuck just inside the band.
BOUNDARY_TOL = 1e-9


def play_step(u_next: Any, y: Any, r: Any) -> Any:
    r"""Exact play update :math:`\max(u_{k+1} - r, \min(u_{k+1} + r, y_k))` (element-wise over plays).

    ``r`` may be a vector (one threshold per play, ``y`` a column of the same length) and ``u_next`` a scalar.
    """
    m = ops(u_next, y)
    if is_symbolic(u_next, y):
        r = ca.DM(np.asarray(r, dtype=float).reshape(-1, 1)) if np.ndim(r) else r
    return m.fmax(u_next - r, m.fmin(u_next + r, y))


def play_rate(u: Any, udot: Any, y: Any, r: Any, tol: float = BOUNDARY_TOL) -> Any:
    r"""Continuous-time play: :math:`\dot y = \dot u\,\chi`, where :math:`\chi = 1` when
    :math:`u - y \ge r - tol` and :math:`\dot u > 0`, or :math:`y - u \ge r - tol` and :math:`\dot u < 0`,
    and :math:`\chi = 0` otherwise (units of u per s).

    The two conditions exclude each other (they need opposite signs of :math:`\dot u`), so their sum is the
    indicator; the expression is branch-free (comparisons only), valid for CasADi symbols and numpy values.
    At the boundary y then moves with u (the distance |u - y| stays r); inside the band y is frozen.
    """
    if is_symbolic(u, udot, y):
        r = ca.DM(np.asarray(r, dtype=float).reshape(-1, 1)) if np.ndim(r) else r
    e = u - y
    chi = (e >= r - tol) * (udot > 0) + (-e >= r - tol) * (udot < 0)
    return udot * chi


def _weights_dot(p: np.ndarray, h: Any) -> Any:
    if is_symbolic(h):
        return ca.mtimes(ca.DM(p).T, h)
    return np.asarray(h, dtype=float) @ p


class Backlash(HysteresisModel):
    r"""Plain backlash: a play operator of half-width r with gain m, :math:`w = m\,F_r[u]`.

    The output stays constant while the input reverses inside a band of width 2r, and follows
    :math:`m(u \mp r)` once it is dragged (the non-smooth backlash of the paper's introduction; Tao and
    Kokotović, *Adaptive Control of Systems with Actuator and Sensor Nonlinearities*, 1996, ch. 4).

    Parameters
    ----------
    r : float
        Half-width of the play (units of u), ``r > 0``.
    m : float
        Slope of the dragged branches (units of w per unit of u), ``m > 0``.

    Notes
    -----
    State: the play output y (``n_states = 1``). Sampled update :func:`play_step` (exact); continuous rate
    :func:`play_rate`. For the IAFC: :math:`w = m u + d(u)` with :math:`d = m (y - u)`, so the slope is
    c = m and :math:`|d| \le m r` always; while dragged, :math:`d = -\mathrm{sgn}(\dot u)\,m r`, which is
    Assumption 2 with d = m r; inside the band it is not.
    """

    n_states = 1
    state_names = ("y",)

    def __init__(self, r: float, m: float = 1.0) -> None:
        r = finite_scalar("r", r)
        m = finite_scalar("m", m)
        if r <= 0:
            raise ParameterError(f"r must be positive (got r={r:g}): the half-width of the play band")
        if m <= 0:
            raise ParameterError(f"m must be positive (got m={m:g}): the slope of the dragged branches")
        self.r, self.m = r, m

    @property
    def parameters(self) -> dict[str, float]:
        """``{'r': ..., 'm': ...}``."""
        return {"r": self.r, "m": self.m}

    @property
    def slope(self) -> float:
        """c = m."""
        return self.m

    @property
    def displacement_bound(self) -> float:
        """|d(u)| = m |y - u| <= m r."""
        return self.m * self.r

    def output(self, u: Any, h: Any) -> Any:
        """``w = m y``."""
        return self.m * h

    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        """:func:`play_rate` with threshold r."""
        return play_rate(u, udot, h, self.r)

    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """:func:`play_step` with threshold r (independent of ``u_prev``: the play is rate-independent)."""
        return play_step(u_next, h, self.r)

    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        """``y = omega0 / m`` (default ``u0``: zero displacement); it must satisfy ``|u0 - y| <= r``."""
        u0 = finite_scalar("u0", u0)
        y = u0 if omega0 is None else finite_scalar("omega0", omega0) / self.m
        if abs(u0 - y) > self.r * (1 + 1e-12):
            raise ParameterError(
                f"omega0={omega0:g} is not reachable at u0={u0:g}: the play needs |u0 - omega0/m| <= r={self.r:g}"
            )
        return np.array([y])


class PrandtlIshlinskii(HysteresisModel):
    r"""Prandtl-Ishlinskii model: a weighted sum of play operators,

    .. math:: w = \sum_{i=0}^{m-1} p_i\,F_{r_i}[u], \qquad 0 \le r_0 < r_1 < \dots < r_{m-1}

    (Krasnosel'skii and Pokrovskii 1989; Kuhnen, *Eur. J. Control* 9 (2003) 407-418). A play with
    :math:`r_0 = 0` is the identity, so :math:`p_0` is the slope of every branch right after a reversal;
    after the input has moved :math:`2 r_i` the slope is :math:`S_i = \sum_{j \le i} p_j`.

    Parameters
    ----------
    r : array_like
        Thresholds (units of u), finite, ``r[0] >= 0``, strictly increasing.
    p : array_like
        Weights (units of w per unit of u), finite, with every partial sum :math:`S_i > 0` (the branches are
        strictly increasing). Non-negative weights give the usual counter-clockwise loops; negative ones are
        allowed under the same condition, as in the inverse model (:meth:`inverse`).

    Notes
    -----
    State: the m play outputs :math:`y_i`. Sampled update :func:`play_step` per play (exact, rate-independent);
    continuous rate :func:`play_rate` per play. For the IAFC: :math:`w = c u + d(u)` with
    :math:`c = \sum_i p_i` and :math:`d = \sum_i p_i (y_i - u)`, :math:`|y_i - u| \le r_i`, so
    :math:`|d| \le \sum_i |p_i| r_i`; once every play is dragged, :math:`d = -\mathrm{sgn}(\dot u) \sum_i p_i r_i`
    (Assumption 2 holds exactly), but for an input excursion shorter than :math:`2 r_{m-1}` after a reversal
    it does not.
    """

    def __init__(self, r: Any, p: Any) -> None:
        r = finite_vector("r", r)
        p = finite_vector("p", p)
        if r.size == 0:
            raise ParameterError("r must hold at least one threshold")
        if p.size != r.size:
            raise ParameterError(f"p must have one weight per threshold (got {p.size} weights, {r.size} thresholds)")
        if r[0] < 0:
            raise ParameterError(f"r must be non-negative (got r[0]={r[0]:g})")
        if np.any(np.diff(r) <= 0):
            raise ParameterError(f"r must be strictly increasing (got r={r.tolist()})")
        S = np.cumsum(p)
        if np.any(S <= 0):
            i = int(np.argmax(S <= 0))
            raise ParameterError(
                f"p must have positive partial sums S_i = p_0 + ... + p_i (got S_{i}={S[i]:g}): S_i is the slope "
                "of a branch once the input has moved 2 r_i past a reversal, and must be > 0"
            )
        self.r, self.p = r, p
        self.n_states = int(r.size)
        self.state_names = tuple(f"y{i}" for i in range(r.size))

    @classmethod
    def uniform(cls, c: float, rho: float, m: int = 8) -> PrandtlIshlinskii:
        r"""m plays with equal weights c/m and thresholds evenly spaced on :math:`[0, 2\rho/c]`.

        Its slope is c and its displacement bound :math:`\sum p_i r_i = \rho`: the same c and
        :math:`\rho` as a backlash-like model with :math:`\rho = (c - B)/\alpha`.
        """
        c = finite_scalar("c", c)
        rho = finite_scalar("rho", rho)
        if c <= 0 or rho <= 0:
            raise ParameterError(f"c and rho must be positive (got c={c:g}, rho={rho:g})")
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 2:
            raise ParameterError(f"m must be an integer >= 2 (got m={m!r})")
        return cls(np.linspace(0.0, 2.0 * rho / c, m), np.full(m, c / m))

    @property
    def parameters(self) -> dict[str, float]:
        """``{'r0': ..., 'p0': ..., 'r1': ...}``, one pair per play."""
        out: dict[str, float] = {}
        for i, (ri, pi) in enumerate(zip(self.r, self.p, strict=True)):
            out[f"r{i}"] = float(ri)
            out[f"p{i}"] = float(pi)
        return out

    @property
    def slope(self) -> float:
        """c = sum of the weights (the slope of a branch once every play is dragged)."""
        return float(np.sum(self.p))

    @property
    def displacement_bound(self) -> float:
        """|d(u)| <= sum |p_i| r_i (each play stays within r_i of u)."""
        return float(np.sum(np.abs(self.p) * self.r))

    def output(self, u: Any, h: Any) -> Any:
        """``w = sum_i p_i y_i``."""
        return _weights_dot(self.p, h)

    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        """:func:`play_rate` for every play."""
        return play_rate(u, udot, h, self.r)

    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """:func:`play_step` for every play (exact for a monotone step; independent of ``u_prev``)."""
        return play_step(u_next, h, self.r)

    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        r"""Plays at :math:`y_i = u_0 - \lambda r_i`, with :math:`\lambda` chosen so that the output is
        ``omega0``: :math:`\lambda = (c u_0 - \omega_0) / \sum_i p_i r_i`, :math:`|\lambda| \le 1`.

        Default ``omega0 = c u0`` (every play at ``u0``, zero displacement: the rest state). ``lambda = 1``
        is the state after a long rise to ``u0``, ``lambda = -1`` after a long fall.
        """
        u0 = finite_scalar("u0", u0)
        c = self.slope
        if omega0 is None:
            return np.full(self.r.size, u0)
        omega0 = finite_scalar("omega0", omega0)
        gap = c * u0 - omega0
        denom = float(np.sum(self.p * self.r))
        if abs(gap) <= 1e-12 * max(1.0, abs(c * u0)):
            return np.full(self.r.size, u0)
        lam = gap / denom if denom != 0 else np.inf
        if not abs(lam) <= 1 + 1e-12:
            raise ParameterError(
                f"omega0={omega0:g} is not reachable at u0={u0:g}: |c u0 - omega0| must not exceed "
                f"sum p_i r_i = {denom:g}"
            )
        return u0 - lam * self.r

    def inverse(self) -> PrandtlIshlinskii:
        r"""The inverse operator, again a Prandtl-Ishlinskii model (Kuhnen 2003; Brokate and Sprekels 1996, sec. 2.3):

        .. math::
            r'_i = \sum_{j=0}^{i} p_j (r_i - r_j), \qquad p'_0 = \frac{1}{p_0}, \qquad
            p'_i = -\frac{p_i}{S_i\,S_{i-1}}, \quad S_i = \sum_{j \le i} p_j,

        so that :math:`\Gamma[\Gamma^{-1}[v]] = v` for every input path when both start at rest
        (``initial_state(u0)`` of this model and ``initial_state(c u0)`` of the inverse). Its weights sum
        to :math:`1/c`, and its partial sums are :math:`1/S_i > 0`.

        Raises
        ------
        ParameterError
            When ``r[0] != 0``: without an identity play the branches start flat after each reversal and the
            model has no inverse.
        """
        if self.r[0] != 0.0:
            raise ParameterError(
                f"the inverse needs r[0] = 0 (got r[0]={self.r[0]:g}): with no identity play the output does not "
                "move for the first 2 r_0 of input after a reversal, so the model is not invertible"
            )
        S = np.cumsum(self.p)
        r_inv = np.array([np.sum(self.p[: i + 1] * (self.r[i] - self.r[: i + 1])) for i in range(self.r.size)])
        p_inv = np.empty_like(self.p)
        p_inv[0] = 1.0 / self.p[0]
        p_inv[1:] = -self.p[1:] / (S[1:] * S[:-1])
        return PrandtlIshlinskii(r_inv, p_inv)
