"""Linear design of the IAFC error dynamics: k, Lambda and P, paper (14)-(15), (22), (28).

Reading of ``k`` (see ``docs/differences.md``): ``k = [k1, ..., kn]`` and the error polynomial (15) is
``s^n + k1 s^(n-1) + ... + kn``. The matrix Lambda of (22) is its companion matrix, ones on the
superdiagonal and last row ``[-kn, ..., -k1]``; ``b = e_n = [0, ..., 0, 1]^T``. The feedback term
``k^T e`` of (13)/(20), with ``e = [e, e', ..., e^(n-1)]``, is ``feedback_gains(k) @ e`` with
``feedback_gains(k) = [kn, ..., k1]`` (minus the last row of Lambda), so that the ideal error
dynamics are ``e' = Lambda e``.

With the paper's ``k = [10, 1]`` and ``Q = 50 I`` the solution of (28),
``Lambda^T P + P Lambda = -Q``, is exactly the paper's ``P = [[255, 25], [25, 5]]``. (The swapped
reading, last row ``[-k1, -k2]``, is also Hurwitz but gives ``P = [[277.5, 2.5], [2.5, 27.5]]``.)

python-control is used for the Lyapunov equation (:func:`control.lyap`) and pole placement
(:func:`control.place`); the poles are the roots of (15) (:func:`numpy.roots`, i.e. the eigenvalues of the
balanced companion matrix), polished by Newton steps and checked against the polynomial.

Numerics (issue #13): (28) is solved for ``Q / ||Q||`` and scaled back (P is linear in Q), so a huge or tiny
Q cannot overflow inside the solver; the condition number of the Lyapunov operator
``X -> Lambda^T X + X Lambda`` (that of ``I (x) Lambda^T + Lambda^T (x) I``) is checked against
:data:`LYAPUNOV_COND_MAX` and the residual ``||Lambda^T P + P Lambda + Q|| / ||Q||`` (Frobenius norms) against
:data:`RESIDUAL_RTOL`; an ill-conditioned k or Q is refused with a :class:`DesignError` that says so and
suggests scaling. Warnings of numpy or scipy raised on the way are turned into that error, never printed.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from ._validate import finite_scalar, finite_vector
from .errors import DesignError, ParameterError

__all__ = [
    "companion",
    "feedback_gains",
    "error_polynomial",
    "error_poles",
    "is_hurwitz",
    "check_hurwitz",
    "as_Q",
    "check_positive_definite",
    "lyapunov_P",
    "check_lyapunov",
    "lyapunov_condition",
    "gains_from_poles",
    "Design",
    "design",
    "linear_analysis",
    "format_polynomial",
]

#: Relative tolerance of the symmetry checks and of the Lyapunov residual ||Lambda^T P + P Lambda + Q|| / ||Q||.
SYMMETRY_RTOL = 1e-9
RESIDUAL_RTOL = 1e-8
#: Largest accepted condition number of the Lyapunov operator of (28): P is then accurate to about
#: ``cond * 2.2e-16 <= 2e-5`` relative; beyond it (e.g. ``k = [1e8, 1]``, condition 1e16) P is refused.
LYAPUNOV_COND_MAX = 1e11
#: Relative tolerance of a P given together with Q (IAFC): ``||Lambda^T P + P Lambda + Q|| / ||Q|| <= P_RTOL``.
P_RTOL = 1e-6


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
    """
    a = _k(k)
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


def check_positive_definite(name: str, M: Any, *, rtol: float = SYMMETRY_RTOL) -> np.ndarray:
    """Check that ``M`` is a finite, square, symmetric positive definite matrix.

    Parameters
    ----------
    name : str
        Name of the matrix in error messages (``"Q"``, ``"P"``).
    M : array_like, shape (n, n)
    rtol : float, optional
        Tolerance of the symmetry check, relative to ``max(1, max|M|)``.

    Returns
    -------
    numpy.ndarray
        The symmetric part ``(M + M^T) / 2``.

    Raises
    ------
    DesignError
        If ``M`` is not square, not finite, not symmetric or not positive definite.
    """
    try:
        a = np.asarray(M, dtype=float)
    except (TypeError, ValueError):
        raise DesignError(f"{name} must be a matrix of real numbers (got {M!r})") from None
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.size == 0:
        raise DesignError(f"{name} must be a non-empty square matrix (got shape {a.shape})")
    if not np.all(np.isfinite(a)):
        raise DesignError(f"{name} must be finite (got {a.tolist()})")
    m = float(np.max(np.abs(a)))
    with np.errstate(all="ignore"):  # scaled by max|M|, so nothing overflows for entries near 1e308
        an = a / m if m > 0 else a
        asym = float(np.max(np.abs(an - an.T))) * m
        if asym > rtol * max(1.0, m):
            raise DesignError(
                f"{name} must be symmetric (got {name} = {a.tolist()}, max |{name} - {name}^T| = "
                f"{asym:.3g})"
            )
        s = 0.5 * a + 0.5 * a.T
        sn = 0.5 * (an + an.T)
    try:
        if m == 0:
            raise np.linalg.LinAlgError
        np.linalg.cholesky(sn)
    except np.linalg.LinAlgError:
        ev = np.linalg.eigvalsh(sn) * m
        raise DesignError(
            f"{name} must be positive definite (got {name} = {s.tolist()} with eigenvalues "
            f"{_fmt_list(ev)})"
        ) from None
    return s


def as_Q(Q: Any, n: int) -> np.ndarray:
    """The weight matrix Q of (28) as an ``(n, n)`` symmetric positive definite matrix.

    Parameters
    ----------
    Q : float or array_like, shape (n, n)
        A scalar ``q > 0`` gives ``q I``; a matrix must be symmetric positive definite.
    n : int
        Order of the error dynamics.

    Raises
    ------
    DesignError
        If Q is a non-positive scalar, has the wrong shape, or is not symmetric positive definite.
    """
    if np.ndim(Q) == 0:
        q = finite_scalar("Q", Q)
        if q <= 0:
            raise DesignError(f"Q must be positive definite: a scalar Q must be > 0 (got Q={q:g})")
        return q * np.eye(n)
    a = np.asarray(Q, dtype=float)
    if a.shape != (n, n):
        raise DesignError(f"Q must have shape ({n}, {n}) to match k (got shape {a.shape})")
    return check_positive_definite("Q", a)


def _pow2_scale(M: np.ndarray) -> float:
    """A power of two near max|M| (scaling by it is exact in binary floating point)."""
    return float(np.ldexp(1.0, int(np.frexp(float(np.max(np.abs(M))))[1]) - 1))


def _lyap(L: np.ndarray, Qm: np.ndarray) -> np.ndarray:
    # control.lyap(A, Q) solves A X + X A^T + Q = 0; with A = Lambda^T this is (28). Solved for Q / 2^e ~ Q /
    # max|Q| and scaled back (P is linear in Q; a power of two keeps it exact) so that the solver never sees
    # huge or tiny numbers.
    q = _pow2_scale(Qm)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        P = np.asarray(control.lyap(L.T, Qm / q), dtype=float)
        P = 0.5 * (P + P.T) * q
    return P


def _residual(L: np.ndarray, P: np.ndarray, Qm: np.ndarray) -> float:
    """``||Lambda^T P + P Lambda + Q||_F / ||Q||_F`` (computed on Q / ||Q||, so it cannot overflow)."""
    q = _pow2_scale(Qm)
    with np.errstate(all="ignore"):
        Pn, Qn = P / q, Qm / q
        r = float(np.linalg.norm(L.T @ Pn + Pn @ L + Qn) / np.linalg.norm(Qn))
    return r if np.isfinite(r) else float("inf")


def lyapunov_condition(k: Any) -> float:
    """Condition number (2-norm) of the Lyapunov operator ``X -> Lambda^T X + X Lambda`` of (28).

    That of the ``n^2 x n^2`` matrix ``I (x) Lambda^T + Lambda^T (x) I``; ``inf`` when it is singular. The
    relative error of a computed P is about this times 2.2e-16. For ``k = [10, 1]`` it is 103.
    """
    L = companion(k)
    n = L.shape[0]
    K = np.kron(np.eye(n), L.T) + np.kron(L.T, np.eye(n))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            c = float(np.linalg.cond(K))
        except np.linalg.LinAlgError:
            c = float("inf")
    return c if np.isfinite(c) else float("inf")


def _ill_conditioned(a: np.ndarray, what: str) -> DesignError:
    p = error_poles(a)
    return DesignError(
        f"the Lyapunov equation (28) for k = {_fmt_list(a)} is ill-conditioned ({what}): a P computed in "
        f"double precision would be wrong. The error poles {_fmt_list(p)} are too close to 0 or span too many "
        "decades; scale the problem: choose k with poles of similar magnitude (e.g. hysfuzz design "
        "--poles ...) or rescale time or the states"
    )


def lyapunov_P(k: Any, Q: Any = 50.0) -> np.ndarray:
    """Solve the Lyapunov equation (28), ``Lambda^T P + P Lambda = -Q``.

    Parameters
    ----------
    k : array_like of float, shape (n,)
        Hurwitz gains ``[k1, ..., kn]``.
    Q : float or array_like, shape (n, n), optional
        Symmetric positive definite weight (scalar ``q`` means ``q I``). Default 50, which with
        ``k = [10, 1]`` gives the paper's ``P = [[255, 25], [25, 5]]``.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Symmetric positive definite P.

    Raises
    ------
    DesignError
        If k is not Hurwitz, Q is not SPD, the problem is ill-conditioned (condition number of the Lyapunov
        operator above :data:`LYAPUNOV_COND_MAX`, or P overflows), P is not positive definite or the relative
        residual ``||Lambda^T P + P Lambda + Q|| / ||Q||`` exceeds :data:`RESIDUAL_RTOL`.
    """
    a = check_hurwitz(k)
    L = companion(a)
    Qm = as_Q(Q, a.size)
    cond = lyapunov_condition(a)
    if not cond <= LYAPUNOV_COND_MAX:
        raise _ill_conditioned(a, f"condition number {cond:.3g} > {LYAPUNOV_COND_MAX:.3g}")
    P = _lyap(L, Qm)
    if not np.all(np.isfinite(P)):
        raise DesignError(
            f"P of (28) overflows for Q with entries up to {float(np.max(np.abs(Qm))):.3g} and k = {_fmt_list(a)}: the "
            "problem is ill-conditioned in double precision (badly scaled); scale Q down (P is proportional "
            "to Q, so the controller only needs P's direction up to the learning rates)"
        )
    P = check_positive_definite("P", P)
    res = _residual(L, P, Qm)
    if not res <= RESIDUAL_RTOL:
        raise DesignError(
            f"P does not solve Lambda^T P + P Lambda = -Q accurately (relative residual {res:.3g} > "
            f"{RESIDUAL_RTOL:.3g}): the problem is ill-conditioned for k = {_fmt_list(a)} and Q with entries "
            f"{float(np.min(np.abs(Qm[Qm != 0]))):.3g} to {float(np.max(np.abs(Qm))):.3g}; scale k or Q"
        )
    return P


def check_lyapunov(k: Any, P: Any, Q: Any = None, *, rtol: float = P_RTOL) -> np.ndarray:
    """Check a P given explicitly against (28) for the gains k; return it symmetrised.

    With ``Q``: ``||Lambda^T P + P Lambda + Q||_F / ||Q||_F <= rtol`` (default :data:`P_RTOL`). Without:
    ``Lambda^T P + P Lambda`` negative definite (then P solves (28) for *some* Q > 0). In both cases P must be
    symmetric positive definite.

    Raises
    ------
    DesignError
        Naming the condition that fails: the relative residual, or the largest eigenvalue of
        ``Lambda^T P + P Lambda`` (which must be negative).
    """
    a = check_hurwitz(k)
    n = a.size
    Pm = np.asarray(P, dtype=float) if not isinstance(P, str) else None
    if Pm is None or Pm.shape != (n, n):
        raise DesignError(f"P must be {n} x {n} (got {P!r})")
    Pm = check_positive_definite("P", Pm)
    L = companion(a)
    if Q is not None:
        Qm = as_Q(Q, n)
        res = _residual(L, Pm, Qm)
        if not res <= rtol:
            raise DesignError(
                f"P does not solve (28) Lambda^T P + P Lambda = -Q for k = {_fmt_list(a)}: relative residual "
                f"||Lambda^T P + P Lambda + Q|| / ||Q|| = {res:.3g} > {rtol:.3g}; give P=None to derive P from "
                "(28), or the P that solves it for this k and Q"
            )
        return Pm
    with np.errstate(all="ignore"):
        M = L.T @ Pm + Pm @ L
        ev = np.linalg.eigvalsh(0.5 * (M + M.T))
    if not np.all(np.isfinite(ev)) or not float(np.max(ev)) < 0:
        raise DesignError(
            f"P does not satisfy (28) for k = {_fmt_list(a)}: Lambda^T P + P Lambda must be negative definite "
            f"but has the eigenvalue {float(np.max(ev)):+.4g}; give P=None (P is then derived from (28) with "
            "Q = 50 I) or Q=... "
        )
    return Pm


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


@dataclass(frozen=True, eq=False)
class Design:
    """Result of :func:`design`: the linear part of the IAFC.

    Attributes
    ----------
    k : numpy.ndarray, shape (n,)
        Gains ``[k1, ..., kn]`` of ``s^n + k1 s^(n-1) + ... + kn`` (15).
    Lambda : numpy.ndarray, shape (n, n)
        Companion matrix (22).
    Q : numpy.ndarray, shape (n, n)
        Weight of the Lyapunov equation (28).
    P : numpy.ndarray, shape (n, n), or None
        Solution of (28); None when k is not Hurwitz (``strict=False``).
    poles : numpy.ndarray of complex, shape (n,)
        Error poles (1/s), sorted.
    hurwitz : bool
        Whether every pole has a negative real part.
    P_positive_definite : bool
        Whether P exists and is positive definite.
    """

    k: np.ndarray
    Lambda: np.ndarray
    Q: np.ndarray
    P: np.ndarray | None
    poles: np.ndarray
    hurwitz: bool
    P_positive_definite: bool

    @property
    def n(self) -> int:
        """Order of the error dynamics."""
        return int(self.k.size)

    @property
    def error_polynomial(self) -> np.ndarray:
        """``[1, k1, ..., kn]``."""
        return error_polynomial(self.k)

    @property
    def feedback_gains(self) -> np.ndarray:
        """``[kn, ..., k1]``, see :func:`feedback_gains`."""
        return feedback_gains(self.k)

    @property
    def b(self) -> np.ndarray:
        """``b = [0, ..., 0, 1]^T`` of (22), shape (n,)."""
        return _b(self.n).reshape(-1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict.

        Keys ``k``, ``Lambda``, ``Q``, ``P`` (None if absent), ``poles``, ``hurwitz``,
        ``P_positive_definite`` and ``error_polynomial``. Matrices are lists of rows; each pole is
        a ``[re, im]`` pair of floats (im = 0 for real poles).
        """
        return {
            "k": self.k.tolist(),
            "error_polynomial": self.error_polynomial.tolist(),
            "Lambda": self.Lambda.tolist(),
            "Q": self.Q.tolist(),
            "P": None if self.P is None else self.P.tolist(),
            "poles": [[float(z.real), float(z.imag)] for z in self.poles],
            "hurwitz": bool(self.hurwitz),
            "P_positive_definite": bool(self.P_positive_definite),
        }


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


def design(k: Any, Q: Any = 50.0, *, strict: bool = True) -> Design:
    """Design the linear part of the IAFC: Lambda (22), its poles (15) and P of (28).

    Parameters
    ----------
    k : array_like of float, shape (n,)
        Gains ``[k1, ..., kn]``; the paper's example 1 uses ``[10, 1]``.
    Q : float or array_like, shape (n, n), optional
        SPD weight of (28), scalar ``q`` meaning ``q I``. Default 50.
    strict : bool, optional
        If True (default) a non-Hurwitz k raises DesignError; if False it is reported with
        ``hurwitz=False``, ``P=None`` and ``P_positive_definite=False``.

    Returns
    -------
    Design

    Raises
    ------
    ParameterError
        If k is empty or not finite.
    DesignError
        If Q is not SPD, or (strict) k is not Hurwitz or P is not positive definite.
    """
    a = _k(k)
    L = companion(a)
    Qm = as_Q(Q, a.size)
    poles = error_poles(a)
    hurwitz = bool(np.all(poles.real < 0))
    P: np.ndarray | None = None
    pd = False
    if strict:
        P = lyapunov_P(a, Qm)
        pd = True
    elif hurwitz:
        try:
            P = lyapunov_P(a, Qm)
            pd = True
        except DesignError:  # ill-conditioned or not positive definite: no P is better than a wrong one
            P = None
            pd = False
    return Design(
        k=_ro(a),
        Lambda=_ro(L),
        Q=_ro(Qm),
        P=None if P is None else _ro(P),
        poles=_ro(poles),
        hurwitz=hurwitz,
        P_positive_definite=pd,
    )


def linear_analysis(sys: Any) -> dict[str, Any]:
    """Poles, zeros, DC gain and stability of a python-control LTI system.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction

    Returns
    -------
    dict
        ``poles`` and ``zeros`` (complex arrays, sorted), ``dcgain`` (float or array; inf for an
        integrator), ``stable`` (all poles in the open left half-plane, or inside the unit circle
        for a discrete-time system) and ``discrete`` (bool).
    """
    if not isinstance(sys, control.LTI):
        raise ParameterError(
            f"sys must be a python-control LTI system (got {type(sys).__name__})"
        )
    poles = np.sort_complex(np.asarray(sys.poles(), dtype=complex))
    zeros = np.sort_complex(np.asarray(sys.zeros(), dtype=complex))
    discrete = bool(sys.isdtime(strict=True))
    stable = bool(np.all(np.abs(poles) < 1) if discrete else np.all(poles.real < 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        dc = sys.dcgain()
    dc = float(np.real(dc)) if np.size(dc) == 1 else np.asarray(dc)
    return {"poles": poles, "zeros": zeros, "dcgain": dc, "stable": stable, "discrete": discrete}
