"""Backlash-like hysteresis of the paper, (2)-(10)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .._symbolic import ops
from .._validate import finite_scalar
from ..errors import ParameterError
from .base import HysteresisModel

__all__ = ["BacklashLike"]

#: Largest accumulated exponent (alpha * total variation) handled in one vectorised block of
#: :meth:`BacklashLike.response`; exp(300) is far from overflow and keeps the block sums exact to rounding.
_BLOCK_EXPONENT = 300.0


class BacklashLike(HysteresisModel):
    r"""Backlash-like hysteresis, paper (2):

    .. math:: \dot\omega = \alpha\,|\dot u|\,(c\,u - \omega) + B\,\dot u,

    with :math:`c > B > 0`. Its output is :math:`\omega = c\,u + d(u)` (3) with a displacement :math:`d(u)`
    that tends to :math:`-\mathrm{sgn}(\dot u)\,(c - B)/\alpha` (Lemma 1, (9)-(10)).

    Parameters
    ----------
    alpha : float
        Rate of approach to the asymptotes (1/units of u); ``alpha > 0`` gives counter-clockwise loops, as in
        the paper; ``alpha < 0`` (clockwise) is accepted but :attr:`displacement_bound` then does not hold.
        Must be non-zero and finite.
    B : float
        Slope of the loop's branches where they leave the asymptotes (units of w per unit of u), ``B > 0``.
    c : float
        Slope of the asymptotes (units of w per unit of u), ``c > B``.

    Notes
    -----
    The state of the model is :math:`\omega` itself (``n_states = 1``). Because (2) is rate-independent,
    over a monotone step of the input from :math:`u_k` to :math:`u_{k+1}`, with
    :math:`s = \mathrm{sgn}(u_{k+1} - u_k)` and :math:`h = s\,(B - c)/\alpha`, it integrates exactly to

    .. math:: \omega_{k+1} = c\,u_{k+1} + h + (\omega_k - c\,u_k - h)\,e^{-\alpha |u_{k+1} - u_k|},

    and :math:`\omega` does not change when :math:`u` does not move (:meth:`exact_step`).
    """

    n_states = 1
    state_names = ("omega",)

    def __init__(self, alpha: float, B: float, c: float) -> None:
        alpha = finite_scalar("alpha", alpha)
        B = finite_scalar("B", B)
        c = finite_scalar("c", c)
        if alpha == 0.0:
            raise ParameterError("alpha must be non-zero (got alpha=0): (2) has no hysteresis loop for alpha = 0")
        if B <= 0.0:
            raise ParameterError(f"B must be positive (got B={B:g}); the paper requires c > B > 0")
        if c <= B:
            raise ParameterError(f"c must exceed B (got c={c:g}, B={B:g}); the paper requires c > B > 0")
        self.alpha = alpha
        self.B = B
        self.c = c

    # -- parameters -------------------------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, float]:
        """``{'alpha': ..., 'B': ..., 'c': ...}``."""
        return {"alpha": self.alpha, "B": self.B, "c": self.c}

    def constraints(self, values: Mapping[str, Any]) -> list[tuple[str, Any]]:
        """The paper's c > B > 0 (Section 2.2) and alpha > 0 (counter-clockwise loops, the case the paper
        treats), as expressions > 0 (:meth:`HysteresisModel.constraints`)."""
        a, B, c = values["alpha"], values["B"], values["c"]
        return [("alpha > 0", a), ("B > 0", B), ("c > B", c - B)]

    @property
    def slope(self) -> float:
        """The slope c of (3), used by the IAFC law (20)."""
        return self.c

    @property
    def displacement_bound(self) -> float:
        r"""Lemma 1 bound :math:`\rho = |c - B| / \alpha` on the displacement (units of w)."""
        return abs(self.c - self.B) / abs(self.alpha)

    # -- the model (2) ------------------------------------------------------------------------------------
    def rate(self, u: Any, udot: Any, omega: Any) -> Any:
        r"""Right-hand side of (2): :math:`\alpha|\dot u|(c u - \omega) + B \dot u` (units of w per s).

        Accepts CasADi symbols or numpy arrays (broadcast).
        """
        m = ops(u, udot, omega)
        return self.alpha * m.fabs(udot) * (self.c * u - omega) + self.B * udot

    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        """Interface form of :meth:`rate`: the state is ``h = [omega]``."""
        return self.rate(u, udot, h)

    def output(self, u: Any, h: Any) -> Any:
        """The output is the state: ``w = omega``."""
        return h

    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """Exact solution of (2) over a monotone input step from ``u_prev`` to ``u_next`` (see Notes).

        Branch-free, so it is valid for CasADi symbols (and code generation) and numpy arrays alike; for
        ``u_next == u_prev`` it returns ``h`` unchanged.
        """
        m = ops(u_prev, u_next, h)
        du = u_next - u_prev
        s = m.sign(du)
        hh = s * (self.B - self.c) / self.alpha
        return self.c * u_next + hh + (h - self.c * u_prev - hh) * m.exp(-self.alpha * m.fabs(du))

    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        """State at rest: ``omega0`` (default ``c * u0``, i.e. zero displacement; the paper's initial rest)."""
        w = self.c * float(u0) if omega0 is None else float(omega0)
        return np.array([w])

    def response(self, u: Any, omega0: float = 0.0) -> np.ndarray:
        r"""Output :math:`\omega` along a sampled input path by the exact monotone-step update.

        Between samples the input is taken to move monotonically (linear interpolation), so the result is
        exact for any sampling of a path that is monotone between samples.

        Parameters
        ----------
        u : array_like, shape (N,)
            Input samples (units of u).
        omega0 : float
            Output at the first sample (units of w); default 0 (initial rest with ``u[0] = 0``).

        Returns
        -------
        numpy.ndarray, shape (N,)
            :math:`\omega` at each sample.

        Notes
        -----
        The displacement :math:`v = \omega - c u` obeys the linear recurrence
        :math:`v_{k+1} = a_k v_k + (1 - a_k) h_k` with :math:`a_k = e^{-\alpha|\Delta u_k|}`,
        :math:`h_k = s_k (B - c)/\alpha`. It is solved in vectorised blocks by cumulative sums in scaled form,
        each block short enough (accumulated exponent <= 300) that nothing overflows: about 50 ns a sample.
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 1:
            raise ParameterError(f"u must be a one-dimensional array of samples (got shape {u.shape})")
        if u.size == 0:
            return np.empty(0)
        if not np.all(np.isfinite(u)):
            raise ParameterError("u must be finite (the input path contains NaN or inf)")
        omega0 = finite_scalar("omega0", omega0)
        du = np.diff(u)
        lam = self.alpha * np.abs(du)  # exponent of each step (>= 0 for alpha > 0)
        h = np.sign(du) * (self.B - self.c) / self.alpha
        v = np.empty(u.size)
        v[0] = omega0 - self.c * u[0]
        if self.alpha < 0:  # clockwise loops: growing exponents, no block trick needed for short paths
            for k in range(du.size):
                a = np.exp(-lam[k])
                v[k + 1] = a * v[k] + (1.0 - a) * h[k]
            return self.c * u + v
        cum = np.concatenate(([0.0], np.cumsum(lam)))
        start = 0
        n = du.size
        while start < n:
            # block covers steps start .. stop-1, with accumulated exponent <= _BLOCK_EXPONENT
            stop = int(np.searchsorted(cum, cum[start] + _BLOCK_EXPONENT, side="right")) - 1
            stop = min(max(stop, start + 1), n)
            L = cum[start : stop + 1] - cum[start]  # L[j] = sum of lam over steps start..start+j-1
            # v_{start+j} = e^{-L_j} (v_start + sum_{i<j} (1 - a_i) h_i e^{L_{i+1}})
            a = np.exp(-lam[start:stop])
            terms = (1.0 - a) * h[start:stop] * np.exp(L[1:])
            S = np.concatenate(([0.0], np.cumsum(terms)))
            v[start : stop + 1] = np.exp(-L) * (v[start] + S)
            start = stop
        return self.c * u + v

    def displacement(self, u: Any, omega: Any = None, omega0: float = 0.0) -> np.ndarray:
        """Hysteretic displacement d(u) = w - c u of (3) (units of w).

        Parameters
        ----------
        u : array_like
            Input samples.
        omega : array_like, optional
            Output samples; computed with :meth:`response` (from ``omega0``) when not given.
        omega0 : float
            Initial output for :meth:`response`.
        """
        u = np.asarray(u, dtype=float)
        w = self.response(u, omega0) if omega is None else np.asarray(omega, dtype=float)
        return w - self.c * u

    # -- the paper's closed forms -----------------------------------------------------------------------
    def explicit(
        self,
        u: Any,
        udot_sign: Any,
        u_s: float,
        u0: float = 0.0,
        omega0: float = 0.0,
    ) -> np.ndarray:
        r"""The paper's explicit solutions (5)-(6), which reduce to (7)-(8) for ``u0 = omega0 = 0``.

        For :math:`\dot u \ge 0` (``udot_sign >= 0``):

        .. math:: \omega = c u + (\omega_0 - c u_0) e^{-\alpha (u - u_0)}
                  + \frac{B - c}{\alpha}\left[1 - (2e^{-|\alpha| u_s} - e^{-2|\alpha| u_s}) e^{\alpha (u_0 - u)}\right]

        and for :math:`\dot u < 0`:

        .. math:: \omega = c u + (\omega_0 - c u_0) e^{\alpha (u - u_0)}
                  + \frac{c - B}{\alpha}\left[1 - (2e^{-|\alpha| u_s} - e^{-2|\alpha| u_s}) e^{\alpha (u - u_0)}\right]

        Parameters
        ----------
        u : array_like
            Input values (``|u| <= u_s``).
        udot_sign : array_like
            Sign of du/dt for each value (or one scalar); ``>= 0`` selects (5)/(7), ``< 0`` (6)/(8).
        u_s : float
            The bound :math:`u_s > 0` of the input (paper: "upper bound (also lower bound)").
        u0, omega0 : float
            Initial conditions; the paper's initial rest is ``u0 = omega0 = 0``.

        Returns
        -------
        numpy.ndarray
            :math:`\omega(u)` on the branch selected by ``udot_sign``.

        Notes
        -----
        These are the branches of the loop the paper draws in Fig. 2 (the factor
        :math:`2e^{-|\alpha|u_s} - e^{-2|\alpha|u_s}` fixes where the branches start at :math:`\pm u_s`); for
        simulation use :meth:`exact_step` / :meth:`response`, which are exact for any input path.
        """
        u = np.asarray(u, dtype=float)
        u_s = finite_scalar("u_s", u_s)
        if u_s <= 0:
            raise ParameterError(f"u_s must be positive (got u_s={u_s:g})")
        sgn = np.asarray(udot_sign, dtype=float)
        a, B, c = self.alpha, self.B, self.c
        K = 2.0 * np.exp(-abs(a) * u_s) - np.exp(-2.0 * abs(a) * u_s)
        up = c * u + (omega0 - c * u0) * np.exp(-a * (u - u0)) + (B - c) / a * (1.0 - K * np.exp(a * (u0 - u)))
        down = c * u + (omega0 - c * u0) * np.exp(a * (u - u0)) + (c - B) / a * (1.0 - K * np.exp(a * (u - u0)))
        return np.where(sgn >= 0, up, down)
