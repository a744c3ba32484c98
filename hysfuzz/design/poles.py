"""The error polynomial (15), its companion matrix Lambda (22), its poles and pole placement.

Reading of ``k``: ``k = [k1, ..., kn]`` and the error polynomial (15) is ``s^n + k1 s^(n-1) + ... + kn``;
Lambda (22) is its companion matrix (ones on the superdiagonal, last row ``[-kn, ..., -k1]``), ``b = e_n``. The
poles are the roots of (15) (:func:`numpy.roots`, i.e. the eigenvalues of the balanced companion matrix), polished
by Newton steps and checked against the polynomial; pole placement uses python-control (:func:`control.place`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._cache import BoundedCache
from .._validate import finite_vector
from ..errors import DesignError, ParameterError

__all__ = [
    "companion",
    "feedback_gains",
    "error_polynomial",
    "error_poles",
    "is_hurwitz",
    "check_hurwitz",
    "gains_from_poles",
    "format_polynomial",
]


def _k(k: Any) -> np.ndarray:
    """Validate the gain vector ``k`` (non-empty, finite, 1-D)."""
    a = finite_vector("k", k)
    if a.size == 0:
        raise ParameterError("k must have at least one gain (got k = [])")
    return a


def _fmt_list(a: Any) -> str:
    a = np.asarray(a)
    if np.iscomplexobj(a):
        return "[" + ", ".join(_fmt_complex(z) for z in a.ravel()) + "]"
    return "[" + ", ".join(f"{float(v):.6g}" for v in a.ravel()) + "]"


def _fmt_complex(z: complex) -> str:
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:.6g}"
    sign = "+" if z.imag > 0 else "-"
    return f"{z.real:.6g}{sign}{abs(z.imag):.6g}j"


def format_polynomial(coeffs: Sequence[float], var: str = "s") -> str:
    """Format polynomial coefficients (highest power first) as ``s^2 + 10 s + 1``."""
    c = np.asarray(coeffs, dtype=float)
    n = c.size - 1
    terms: list[str] = []
    for i, v in enumerate(c):
        p = n - i
        if v == 0 and not (n == 0):
            continue
        mag = abs(v)
        mono = "" if p == 0 else (var if p == 1 else f"{var}^{p}")
        body = f"{mag:g}" if (mag != 1 or p == 0) else ""
        body = f"{body} {mono}".strip() if body and mono else (body or mono)
        if not terms:
            terms.append(("-" if v < 0 else "") + body)
        else:
            terms.append(("- " if v < 0 else "+ ") + body)
    return " ".join(terms) if terms else "0"


def companion(k: Any) -> np.ndarray:
    """Companion matrix Lambda of the error polynomial, paper (22).

    Parameters
    ----------
    k : array_like of float, shape (n,)
        Gains ``[k1, ..., kn]`` of ``s^n + k1 s^(n-1) + ... + kn`` (units 1/s^i for ``k_i``).

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Ones on the superdiagonal, last row ``[-kn, ..., -k1]``.
    """
    a = _k(k)
    n = a.size
    L = np.eye(n, k=1)
    L[-1, :] = -a[::-1]
    return L


def feedback_gains(k: Any) -> np.ndarray:
    """Row vector of the feedback term ``k^T e`` of (13)/(20), ``[kn, ..., k1]``.

    ``feedback_gains(k) @ e`` with ``e = [e, e', ..., e^(n-1)]`` gives ``kn e + ... + k1 e^(n-1)``,
    so that (14) ``e^(n) = -feedback_gains(k) @ e`` is ``e' = Lambda e`` (minus Lambda's last row).
    """
    return _k(k)[::-1].copy()


def error_polynomial(k: Any) -> np.ndarray:
    """Coefficients ``[1, k1, ..., kn]`` of the error polynomial (15), highest power first."""
    return np.concatenate([[1.0], _k(k)])


def _b(n: int) -> np.ndarray:
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    return b


def error_poles(k: Any) -> np.ndarray:
    """Poles of the error dynamics ``e' = Lambda e`` (roots of (15)), in 1/s.

    The roots of ``[1, k1, ..., kn]`` by :func:`numpy.roots` (eigenvalues of the balanced companion matrix),
    each polished by Newton steps on the polynomial and then checked: the polynomial's value at each root must
    be at rounding level relative to ``sum |c_i| |s|^i``. This gets both roots of ``s^2 + 1e10 s + 1``
    (about ``-1e10`` and ``-1e-10``) to full relative accuracy, where the eigenvalues of the unbalanced
    state-space model give ``[0, -1e10]``.

    Returns
    -------
    numpy.ndarray of complex, shape (n,)
        Sorted by real part, then imaginary part (:func:`numpy.sort_complex`).

    Raises
    ------
    DesignError
        When the roots cannot be computed accurately (the check above fails).

    Notes
    -----
    The poles are kept by the bytes of ``k`` (a bounded cache: a sweep builds a controller per run with the
    same gains); a k whose roots cannot be computed is not kept and raises each time.
    """
    a = _k(k)
    key = a.tobytes()
    hit, kept = _POLES.lookup(key)
    if hit:
        return kept.copy()
    r = _error_poles(a)
    _POLES.store(key, r.copy())
    return r


#: error_poles by the bytes of k (float64, 1-D: the shape is the byte count / 8)
_POLES = BoundedCache(256)


def _error_poles(a: np.ndarray) -> np.ndarray:
    """:func:`error_poles` of the validated gains ``a``, computed."""
    c = error_polynomial(a)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        r = np.asarray(np.roots(c), dtype=complex)
        dc = np.polyder(c)
        for _ in range(3):  # Newton polishing (simple roots converge quadratically; a multiple root stays put)
            pv, dv = np.polyval(c, r), np.polyval(dc, r)
            step = np.where(dv != 0, pv / np.where(dv != 0, dv, 1), 0)
            cand = r - step
            better = np.isfinite(cand) & (np.abs(np.polyval(c, cand)) < np.abs(pv))
            r = np.where(better, cand, r)
        scale = np.polyval(np.abs(c), np.abs(r))
        rel = np.abs(np.polyval(c, r)) / np.where(scale > 0, scale, 1)
    if r.size != a.size or not np.all(np.isfinite(r)) or not np.all(rel <= 1e-8):
        raise DesignError(
            f"the poles of {format_polynomial(c)} cannot be computed accurately in double precision "
            f"(got {_fmt_list(r)}); scale k (the poles span too many decades)"
        )
    # conjugate pairs: make the imaginary parts exactly symmetric, real roots exactly real
    r = np.where(np.abs(r.imag) <= 1e-14 * np.abs(r), r.real + 0j, r)
    return np.sort_complex(r)


def is_hurwitz(k: Any) -> bool:
    """True if every root of the error polynomial (15) has a negative real part."""
    return bool(np.all(error_poles(k).real < 0))


def check_hurwitz(k: Any) -> np.ndarray:
    """Return ``k`` as an array if it is Hurwitz, else raise DesignError.

    Raises
    ------
    ParameterError
        If ``k`` is empty or not finite.
    DesignError
        ``k = [-1, 1] is not Hurwitz: the error polynomial s^2 - s + 1 has poles [...] with
        non-negative real part``.
    """
    a = _k(k)
    p = error_poles(a)
    bad = p[p.real >= 0]
    if bad.size:
        raise DesignError(
            f"k = {_fmt_list(a)} is not Hurwitz: the error polynomial "
            f"{format_polynomial(error_polynomial(a))} has poles {_fmt_list(bad)} "
            "with non-negative real part"
        )
    return a


def _poles(poles: Any) -> np.ndarray:
    try:
        p = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError):
        raise ParameterError(f"poles must be numbers (got {poles!r})") from None
    if p.ndim == 0:
        p = p.reshape(1)
    if p.ndim != 1 or p.size == 0:
        raise ParameterError(f"poles must be a non-empty 1-D list (got shape {p.shape})")
    if not np.all(np.isfinite(p)):
        raise ParameterError(f"poles must be finite (got {_fmt_list(p)})")
    scale = max(1.0, float(np.max(np.abs(p))))
    tol = 1e-9 * scale
    p = np.where(np.abs(p.imag) <= tol, p.real + 0j, p)
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), rtol=0, atol=tol):
        raise ParameterError(
            f"poles must come in complex-conjugate pairs so that k is real (got {_fmt_list(p)})"
        )
    return p


def gains_from_poles(poles: Any) -> np.ndarray:
    """Gains ``k = [k1, ..., kn]`` that put the error poles (roots of (15)) at ``poles``.

    Uses python-control's pole placement on the chain of integrators ``A0`` (ones on the
    superdiagonal), ``b = e_n``: ``Lambda = A0 - b K`` so ``k = K`` reversed. ``control.place``
    (scipy's ``place_poles``) rejects a pole repeated more than ``rank(b) = 1`` times; repeated
    poles are then placed with ``control.acker``. The result is checked against
    :func:`numpy.poly`. The poles are not required to be stable: call :func:`check_hurwitz` or
    :func:`design` for that.

    Parameters
    ----------
    poles : array_like of complex, shape (n,)
        Desired error poles (1/s); complex poles must come in conjugate pairs.

    Returns
    -------
    numpy.ndarray of float, shape (n,)

    Raises
    ------
    ParameterError
        If poles are empty, non-finite or not closed under conjugation.
    DesignError
        If the placement disagrees with ``numpy.poly(poles)``.
    """
    import control  # here, not at import: python-control takes a second to import

    p = _poles(poles)
    n = p.size
    A0 = np.eye(n, k=1)
    b = _b(n)
    place_arg = p.real if np.all(p.imag == 0) else p
    try:
        K = np.asarray(control.place(A0, b, place_arg), dtype=float)
    except ValueError:
        K = np.asarray(control.acker(A0, b, place_arg), dtype=float)
    k = K.reshape(-1)[::-1].copy()
    ref = np.real(np.poly(p))[1:]
    if not np.allclose(k, ref, rtol=1e-6, atol=1e-9 * max(1.0, float(np.max(np.abs(ref))))):
        raise DesignError(
            f"pole placement gave k = {_fmt_list(k)} but numpy.poly(poles) gives "
            f"{_fmt_list(ref)} for poles {_fmt_list(p)}"
        )
    return k
