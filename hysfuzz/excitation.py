r"""Input signals for identification experiments: a multisine and a chirp, sized to excite the hysteresis.

A hysteresis loop is excited only when the input **reverses**: on a monotone input the backlash-like model (2)
follows one branch, :math:`\omega = cu + h + (\omega_0 - cu_0 - h)e^{-\alpha|u - u_0|}` with
:math:`h = \pm(B - c)/\alpha`, and after a swing of :math:`\Delta u` the memory of the reversal has decayed by
:math:`e^{-\alpha\Delta u}`. A swing much shorter than :math:`1/\alpha` sees only the slope B right after the
reversal (B is excited, alpha and c barely); a swing much longer sees mostly the asymptotes (c and the offset
:math:`(c - B)/\alpha` excited). An input that reverses often, with swings of about :math:`1/\alpha` to a few
:math:`1/\alpha`, excites all three: :func:`reversal_amplitude` gives the peak amplitude whose full swing
(twice the amplitude) lets the branch come within ``1 - depth`` of its asymptote,
:math:`A = -\ln(1 - \mathrm{depth})/(2\alpha)` (1.5/alpha for depth 0.95). A multisine adds smaller inner
reversals around the large ones.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validate import finite_scalar, positive
from .errors import ParameterError

__all__ = ["multisine", "chirp", "reversal_amplitude", "reversals"]


def _times(t: Any) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ParameterError("t must be a strictly increasing one-dimensional array of at least 2 finite times")
    return t


def reversal_amplitude(alpha: float, depth: float = 0.95) -> float:
    r"""The peak amplitude A whose full swing 2A brings the backlash-like branch within ``1 - depth`` of its
    asymptote: :math:`A = -\ln(1 - \mathrm{depth}) / (2\alpha)` (module docstring; units of u).

    Parameters
    ----------
    alpha : float
        The model's alpha (a guess is enough), > 0 (1/units of u).
    depth : float
        In (0, 1): how far into the loop each swing should go.
    """
    alpha = positive("alpha", alpha)
    depth = finite_scalar("depth", depth)
    if not 0 < depth < 1:
        raise ParameterError(f"depth must lie in (0, 1) (got depth={depth:g})")
    return float(-np.log1p(-depth) / (2.0 * alpha))


def reversals(u: Any) -> int:
    """How many times the samples ``u`` change direction."""
    d = np.diff(np.asarray(u, dtype=float))
    s = np.sign(d[d != 0])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def multisine(t: Any, frequencies: Any, amplitude: float, *, offset: float = 0.0) -> np.ndarray:
    r"""A multisine with Schroeder phases, scaled to the peak ``amplitude`` over ``t``:
    :math:`u = u_0 + A\,s(t)/\max|s|`, :math:`s = \sum_k \cos(2\pi f_k t + \phi_k)`,
    :math:`\phi_k = -\pi k(k - 1)/K` (Schroeder, *IEEE Trans. Inf. Theory* 16 (1970) 85-89: a low crest factor).

    Parameters
    ----------
    t : array_like
        Sample times (s).
    frequencies : array_like
        The K frequencies (Hz), > 0, below the Nyquist frequency of ``t``.
    amplitude : float
        Peak amplitude (units of u), > 0 (see :func:`reversal_amplitude`).
    offset : float
        The mean level u_0.
    """
    t = _times(t)
    f = np.atleast_1d(np.asarray(frequencies, dtype=float))
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ParameterError(f"frequencies must be positive numbers (got {frequencies!r})")
    nyq = 0.5 / float(np.mean(np.diff(t)))
    if np.any(f >= nyq):
        raise ParameterError(f"frequencies must lie below the Nyquist frequency {nyq:g} Hz (got max {f.max():g})")
    A = positive("amplitude", amplitude)
    K = f.size
    k = np.arange(1, K + 1)
    phi = -np.pi * k * (k - 1) / K
    s = np.cos(2 * np.pi * np.outer(t, f) + phi).sum(axis=1)
    return finite_scalar("offset", offset) + A * s / np.max(np.abs(s))


def chirp(t: Any, f0: float, f1: float, amplitude: float, *, offset: float = 0.0) -> np.ndarray:
    r"""A linear chirp from ``f0`` to ``f1`` Hz over ``t``: :math:`u = u_0 + A\sin(2\pi(f_0\tau + (f_1 - f_0)
    \tau^2/(2T)))`, :math:`\tau = t - t_0`, T the duration; it reverses twice a period, more often as it goes.
    """
    t = _times(t)
    f0, f1 = positive("f0", f0), positive("f1", f1)
    A = positive("amplitude", amplitude)
    tau = t - t[0]
    T = float(tau[-1])
    return finite_scalar("offset", offset) + A * np.sin(2 * np.pi * (f0 * tau + (f1 - f0) * tau**2 / (2 * T)))
