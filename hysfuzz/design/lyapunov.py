"""The Lyapunov equation (28), ``Lambda^T P + P Lambda = -Q``, and the checks of Q and P.

python-control solves (28) (:func:`control.lyap`). Numerics (issue #13): (28) is solved for ``Q / ||Q||`` and scaled
back (P is linear in Q), so a huge or tiny Q cannot overflow inside the solver; the condition number of the
Lyapunov operator ``X -> Lambda^T X + X Lambda`` (that of ``I (x) Lambda^T + Lambda^T (x) I``) is checked against
:data:`LYAPUNOV_COND_MAX` and the residual ``||Lambda^T P + P Lambda + Q|| / ||Q||`` (Frobenius norms) against
:data:`RESIDUAL_RTOL`; an ill-conditioned k or Q is refused with a :class:`~hysfuzz.errors.DesignError` that says so
and suggests scaling. Warnings of numpy or scipy raised on the way are turned into that error, never printed.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .._cache import BoundedCache
from .._validate import finite_scalar, real_array
from ..errors import DesignError
from .poles import _fmt_list, check_hurwitz, companion, error_poles

__all__ = [
    "as_Q",
    "check_positive_definite",
    "lyapunov_P",
    "check_lyapunov",
    "lyapunov_condition",
    "SYMMETRY_RTOL",
    "RESIDUAL_RTOL",
    "LYAPUNOV_COND_MAX",
    "P_RTOL",
]

#: Relative tolerance of the symmetry checks and of the Lyapunov residual ||Lambda^T P + P Lambda + Q|| / ||Q||.
SYMMETRY_RTOL = 1e-9
RESIDUAL_RTOL = 1e-8
#: Largest accepted condition number of the Lyapunov operator of (28): P is then accurate to about
#: ``cond * 2.2e-16 <= 2e-5`` relative; beyond it (e.g. ``k = [1e8, 1]``, condition 1e16) P is refused.
LYAPUNOV_COND_MAX = 1e11
#: Relative tolerance of a P given together with Q (IAFC): ``||Lambda^T P + P Lambda + Q|| / ||Q|| <= P_RTOL``.
P_RTOL = 1e-6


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
    ParameterError
        If ``M`` holds something other than real numbers (a bool, a string).
    DesignError
        If ``M`` is not square, not finite, not symmetric or not positive definite.
    """
    a = real_array(name, M)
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
    a = real_array("Q", Q)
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
    import control  # here, not at import: python-control takes a second to import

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

    Notes
    -----
    A P that passes is kept by the bytes of k, P, Q and rtol (a bounded cache: a sweep builds a controller per
    run with the same P); one that fails is not kept and raises each time.

    Raises
    ------
    DesignError
        Naming the condition that fails: the relative residual, or the largest eigenvalue of
        ``Lambda^T P + P Lambda`` (which must be negative).
    """
    a = check_hurwitz(k)
    # the cache key: the bytes of the arguments as float arrays (bools and strings refused first)
    Pk = real_array("P", P)
    Qk = None if Q is None else real_array("Q", Q)
    try:
        key = (a.tobytes(), Pk.shape, Pk.tobytes(), None if Qk is None else (Qk.shape, Qk.tobytes()), float(rtol))
    except (TypeError, ValueError):
        key = None
    if key is not None:
        hit, kept = _CHECKED.lookup(key)
        if hit:
            return kept.copy()
    Pm = _check_lyapunov(a, P, Q, rtol)
    if key is not None:
        _CHECKED.store(key, Pm.copy())
    return Pm


#: the P that check_lyapunov accepted, by the bytes of its arguments
_CHECKED = BoundedCache(256)


def _check_lyapunov(a: np.ndarray, P: Any, Q: Any, rtol: float) -> np.ndarray:
    """:func:`check_lyapunov` for Hurwitz gains ``a``, computed."""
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
