"""Fuzzy basis functions xi(x) of a grid rule base, paper (17) (and eta(x) of (19)), numpy and CasADi."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from .._frozen import Frozen, readonly
from .._validate import finite_vector, positive_integer, real_array
from ..errors import ParameterError
from .memberships import _clip_range, _clip_range_sets

__all__ = ["FuzzyBasis"]


class FuzzyBasis(Frozen):
    """Fuzzy basis functions xi(x) of a grid rule base, paper (17) (and eta(x) of (19)).

    Input ``i`` has the Gaussian memberships ``exp(-(x_i - c_i^j)^2 / (2 w_i^2))``,
    ``j = 1..p_i`` (paper (32)); the rules are all the combinations of one membership per input
    (product inference), so there are ``size = p_1 * ... * p_n`` rules.

    **Rule order.** Rules are numbered in C order over the grid, the last input varying fastest
    (the order of :func:`numpy.ndindex`): rule ``l`` with multi-index ``(l_1, ..., l_n)`` has flat
    index ``np.ravel_multi_index((l_1, ..., l_n), (p_1, ..., p_n))``. For two inputs with centres
    ``[-10, -5, 0, 5, 10]`` rule 0 is ``(-10, -10)``, rule 1 is ``(-10, -5)`` and rule 5 is
    ``(-5, -10)``.
    The entries of ``theta`` in :class:`FuzzyApproximator` follow the same order.

    Parameters
    ----------
    centres : sequence of sequences of float
        One list of membership centres per input (units of that input), each non-empty, finite and
        strictly increasing.
    widths : float, sequence of float or sequence of sequences of float, optional
        Gaussian width (standard deviation) of the memberships: a scalar for all inputs, one value per
        input, or one list per input with a width per set (``[[0.5, 1, 0.5], [2, 2]]``); finite and
        > 0. Default 1, as in the paper's (32)-(33).
    name : str, optional
        Name of the CasADi function built by :attr:`function` (a valid identifier).
        Default ``"xi"``.

    Raises
    ------
    ParameterError
        If a rule above is broken; the message names ``centres``, ``widths`` or ``name``.

    Notes
    -----
    The denominator of (17) factorises over a grid, so
    ``xi^l(x) = prod_i mu_i^{l_i}(x_i) / sum_j mu_i^j(x_i)``. Each factor is a softmax over the
    exponents ``a_j = -(x_i - c_j)^2 / (2 w_i^2)`` and is computed after subtracting
    ``max_j a_j``; the shift cancels exactly, so the values (and CasADi derivatives) are those of
    (17), but far-away points no longer underflow to ``0/0``. The exponents are evaluated up to a
    common constant as ``d_j = a_j - a_1 = (c_j - c_1)(2 x - c_j - c_1) / (2 w^2)`` (``c_1`` the
    first centre of the input), which is exact in exact arithmetic, linear in ``x`` and keeps the
    centres apart in floating point even for ``|x| ~ 1e150`` (where ``(x - c_j)^2`` would round to
    the same number for every ``j``); the maximum is subtracted with ``numpy.max`` or CasADi's
    ``mmax``. Beyond ``hi_i = c_last + L_i`` (and below ``lo_i = c_1 - L_i``), with
    ``L_i = 800 w_i^2 / (smallest gap between the centres of input i)``, every membership but the edge one
    is below ``exp(-800)``, i.e. exactly 0 in double precision, so ``x_i`` is first clipped to
    ``[lo_i, hi_i]``: the values are unchanged (bit for bit) and nothing overflows however large ``|x_i|``
    is (``1e308``, ``inf``) or however narrow the widths. NaN inputs give NaN.

    With a width per set that differ on an input, that input's exponents
    ``a_j = -(x_i - c_j)^2 / (2 w_{ij}^2)`` are evaluated directly (the linear form above needs one width)
    and, far out, the widest set takes over; the clip range is found numerically (the points beyond
    which the normalised memberships are one-hot in double precision). An input whose per-set widths are
    all equal is the one-width case, bit for bit.
    """

    # the public path, where the class lived before hysfuzz.fuzzy became a package: the value key hashes
    # ``module.qualname`` (hysfuzz._frozen), so it stays stable across the move, and pickles name the public path
    __module__ = "hysfuzz.fuzzy"

    def __init__(
        self,
        centres: Sequence[Sequence[float]],
        widths: float | Sequence[float] = 1.0,
        name: str = "xi",
    ) -> None:
        if isinstance(centres, (str, bytes)) or not isinstance(centres, Sequence | np.ndarray):
            raise ParameterError(
                f"centres must be a sequence of centre lists, one per input (got {centres!r})"
            )
        if len(centres) == 0:
            raise ParameterError("centres must list the centres of at least one input (got [])")
        if all(np.ndim(ci) == 0 for ci in centres):
            raise ParameterError(
                f"centres must be one list of centres per input, e.g. [{list(centres)!r}] for one input "
                f"(got the flat list {list(centres)!r}, which would be {len(centres)} inputs with one set each)"
            )
        cs: list[np.ndarray] = []
        for i, ci in enumerate(centres):
            if np.ndim(ci) == 0:
                raise ParameterError(
                    f"centres[{i}] must be a list of centres of input {i} (got the number {ci!r}); give one list "
                    "of centres per input"
                )
            a = finite_vector(f"centres[{i}]", ci)
            if a.size == 0:
                raise ParameterError(f"centres[{i}] must be non-empty (got [])")
            if a.size > 1 and not np.all(np.diff(a) > 0):
                raise ParameterError(
                    f"centres[{i}] must be strictly increasing (got {a.tolist()})"
                )
            a.setflags(write=False)
            cs.append(a)
        n = len(cs)
        set_w: list[np.ndarray | None] = [None] * n
        if (not isinstance(widths, (str, bytes)) and isinstance(widths, Sequence | np.ndarray)
                and any(np.ndim(wi) > 0 for wi in widths)):
            # a width per set: one list per input
            if len(widths) != n:
                raise ParameterError(f"widths must have one list of widths per input, {n} (got {len(widths)})")
            per_input = []
            for i, (ci, wi) in enumerate(zip(cs, widths, strict=True)):
                a = finite_vector(f"widths[{i}]", np.atleast_1d(real_array(f"widths[{i}]", wi)))
                if a.size == 1:
                    a = np.full(ci.size, float(a[0]))
                if a.size != ci.size:
                    raise ParameterError(f"widths[{i}] must have one width per set of input {i}, {ci.size} "
                                         f"(got {a.size})")
                if np.any(a <= 0):
                    raise ParameterError(f"widths must be finite and > 0 (got widths[{i}]={a.tolist()})")
                if np.all(a == a[0]):
                    per_input.append(float(a[0]))
                else:
                    a.setflags(write=False)
                    set_w[i] = a
                    per_input.append(float(np.max(a)))
            widths = per_input
        w = real_array("widths", widths)
        if w.ndim == 0:
            w = np.full(n, float(w))
        if w.ndim != 1 or w.size != n:
            raise ParameterError(
                f"widths must be a scalar or have one value per input, {n} "
                f"(got {np.asarray(widths).tolist()})"
            )
        if not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ParameterError(f"widths must be finite and > 0 (got widths={w.tolist()})")
        limit = float(np.finfo(float).max) / 10.0
        for i, (c, w_max, sw) in enumerate(zip(cs, w, set_w, strict=True)):
            span = float(c[-1] - c[0])
            # the exponents d_j = (c_j - c_1)(2 x - c_j - c_1) / (2 w^2) reach about span^2 / w^2 on the clip range;
            # with a width per set every set's width is checked (the narrowest one overflows first)
            wi = float(w_max if sw is None else np.min(sw))
            if 2.0 * wi * wi < np.finfo(float).tiny or (span > 0 and span / wi > np.sqrt(limit)):
                raise ParameterError(
                    f"widths[{i}]={wi:g} is too small for the centres of input {i} (span {span:g}): the exponents "
                    f"of the memberships overflow and they would be 0/0 (NaN); use widths[{i}] >= "
                    f"{max(span / np.sqrt(limit), np.sqrt(np.finfo(float).tiny)):.3g} (memberships this narrow are "
                    "one-hot anyway)"
                )
        if not isinstance(name, str) or not name.isidentifier():
            raise ParameterError(f"name must be a valid identifier (got name={name!r})")
        w = w.copy()
        w.setflags(write=False)
        self._centres = tuple(cs)
        self._widths = w
        self._name = name
        self._shape = tuple(c.size for c in cs)
        self._set_widths = tuple(set_w)
        self._clip = tuple(_clip_range(c, float(wi)) if sw is None else _clip_range_sets(c, sw)
                           for c, wi, sw in zip(cs, w, set_w, strict=True))

    @classmethod
    def uniform(
        cls,
        lo: float | Sequence[float],
        hi: float | Sequence[float],
        n: int | Sequence[int],
        *,
        crossing: float = 0.5,
        inputs: int | None = None,
        name: str = "xi",
    ) -> FuzzyBasis:
        r"""A grid basis with ``n`` evenly spaced sets over ``[lo, hi]`` on each input, widths from the spacing.

        Centres ``numpy.linspace(lo_i, hi_i, n_i)``; the width of input i is chosen so that neighbouring
        memberships cross at the grade ``crossing``:
        :math:`\exp(-(\Delta_i/2)^2 / (2 w_i^2)) = \text{crossing}`, i.e.
        :math:`w_i = \Delta_i / (2\sqrt{-2\ln \text{crossing}})` with :math:`\Delta_i` the spacing
        (``crossing = 0.5``: :math:`w_i \approx 0.425\,\Delta_i`, the half-maximum crossing).

        Parameters
        ----------
        lo, hi : float or sequence of float
            Range of each input (units of the input), ``lo < hi``; a scalar is used for every input.
        n : int or sequence of int
            Number of sets on each input, ``>= 2``.
        crossing : float
            Membership grade at which neighbouring sets cross, ``0 < crossing < 1``.
        inputs : int, optional
            Number of inputs when ``lo``, ``hi`` and ``n`` are all scalars (default 1).
        name : str
            Name of the CasADi function.

        Returns
        -------
        FuzzyBasis

        Examples
        --------
        >>> b = FuzzyBasis.uniform([-1, -2], [1, 2], 5)
        >>> [c.tolist() for c in b.centres]
        [[-1.0, -0.5, 0.0, 0.5, 1.0], [-2.0, -1.0, 0.0, 1.0, 2.0]]
        """
        if not (isinstance(crossing, (int, float, np.floating)) and not isinstance(crossing, bool)
                and 0.0 < float(crossing) < 1.0):
            raise ParameterError(f"crossing must be a number in (0, 1) (got crossing={crossing!r})")
        sizes = [np.size(v) for v in (lo, hi, n) if np.ndim(v) > 0]
        if inputs is not None:
            sizes.append(positive_integer("inputs", inputs))
        m = sizes[0] if sizes else 1
        if any(s != m for s in sizes):
            raise ParameterError(
                f"lo, hi, n (and inputs) must give the same number of inputs (got lo={np.asarray(lo).tolist()}, "
                f"hi={np.asarray(hi).tolist()}, n={np.asarray(n).tolist()}, inputs={inputs})"
            )
        los = finite_vector("lo", np.broadcast_to(real_array("lo", lo), (m,)))
        his = finite_vector("hi", np.broadcast_to(real_array("hi", hi), (m,)))
        ns = list(np.broadcast_to(np.asarray(n, dtype=object), (m,)))
        centres, widths = [], []
        k = 2.0 * np.sqrt(-2.0 * np.log(float(crossing)))
        for i in range(m):
            ni = ns[i]
            if not isinstance(ni, (int, np.integer)) or isinstance(ni, bool) or ni < 2:
                raise ParameterError(f"n must be an integer >= 2 on every input (got n={ni!r} on input {i})")
            if not los[i] < his[i]:
                raise ParameterError(f"lo must be below hi on every input (got lo={los[i]:g}, hi={his[i]:g} "
                                     f"on input {i})")
            c = np.linspace(los[i], his[i], int(ni))
            centres.append(c)
            widths.append((c[1] - c[0]) / k)
        return cls(centres, widths, name=name)

    def _key_fields(self) -> dict[str, Any]:
        fields = {"centres": [c for c in self._centres], "widths": self._widths, "name": self._name}
        if any(sw is not None for sw in self._set_widths):  # a width per set: the per-input widths do not say it
            fields["set_widths"] = list(self.set_widths)
        return fields

    # ------------------------------------------------------------------ properties
    @property
    def n_inputs(self) -> int:
        """Number of inputs ``n``."""
        return len(self._centres)

    @property
    def size(self) -> int:
        """Number of rules (basis functions), ``p_1 * ... * p_n`` (25 for 5x5, 9 for 3x3)."""
        return math.prod(self._shape)

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape ``(p_1, ..., p_n)``."""
        return self._shape

    @property
    def centres(self) -> tuple[np.ndarray, ...]:
        """Centre lists, one read-only array per input (units of the input)."""
        return self._centres

    @property
    def widths(self) -> np.ndarray | tuple[np.ndarray, ...]:
        """Gaussian width of each input, shape ``(n,)`` (units of the input); for a basis with a width per set
        that differ on some input, :attr:`set_widths` instead (a tuple of per-set arrays)."""
        if any(sw is not None for sw in self._set_widths):
            return self.set_widths
        return self._widths

    @property
    def set_widths(self) -> tuple[np.ndarray, ...]:
        """The width of every set, one read-only array per input (shape ``(p_i,)``, units of the input)."""
        out = []
        for c, wi, sw in zip(self._centres, self._widths, self._set_widths, strict=True):
            out.append(readonly(np.full(c.size, float(wi)) if sw is None else sw))
        return tuple(out)

    @property
    def name(self) -> str:
        """Name of the CasADi function."""
        return self._name

    @cached_property
    def rule_centres(self) -> np.ndarray:
        """Centres of the rules, shape ``(size, n)``, in C order (last input fastest)."""
        grids = np.meshgrid(*self._centres, indexing="ij")
        return readonly(np.stack([g.ravel() for g in grids], axis=1))

    # ------------------------------------------------------------------ numpy
    def _factor(self, i: int, xi: np.ndarray) -> np.ndarray:
        """Normalised memberships of input ``i`` at points ``xi`` (N,), shape (N, p_i)."""
        c = self._centres[i]
        if self._set_widths[i] is not None:  # a width per set (class Notes)
            xi = np.clip(xi, *self._clip[i])
            with np.errstate(over="ignore", invalid="ignore"):
                a = -((xi[:, None] - c[None, :]) ** 2) / (2.0 * self._set_widths[i][None, :] ** 2)
                e = np.exp(a - a.max(axis=1, keepdims=True))
                return e / e.sum(axis=1, keepdims=True)
        w2 = 2.0 * self._widths[i] ** 2
        c0 = c[0]
        xi = np.clip(xi, *self._clip[i])  # exact: beyond the range the result is one-hot (class Notes)
        with np.errstate(over="ignore", invalid="ignore"):
            # a_j - a_0 in a linear form of x that keeps the centres apart for huge |x|
            d = (c[None, :] - c0) * (2.0 * xi[:, None] - c[None, :] - c0) / w2
            e = np.exp(d - d.max(axis=1, keepdims=True))
            return e / e.sum(axis=1, keepdims=True)

    def __call__(self, x: Any) -> np.ndarray:
        """Evaluate xi(x), paper (17).

        Parameters
        ----------
        x : array_like, shape (n,) or (N, n)
            One point or ``N`` points of the input space.

        Returns
        -------
        numpy.ndarray, shape (size,) or (N, size)
            Non-negative basis values summing to 1 over the rules (rule order: see the class).

        Raises
        ------
        ParameterError
            If ``x`` does not have shape ``(n,)`` or ``(N, n)``.
        """
        try:
            a = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"x must be an array of real numbers (got {x!r})") from None
        n = self.n_inputs
        single = a.ndim == 1 or (a.ndim == 0 and n == 1)
        if a.ndim == 0 and n == 1:
            a = a.reshape(1, 1)
        elif a.ndim == 1 and a.size == n:
            a = a.reshape(1, n)
        elif not (a.ndim == 2 and a.shape[1] == n):
            raise ParameterError(
                f"x must have shape ({n},) or (N, {n}) for a basis of {n} input(s) (got {a.shape})"
            )
        out = self._factor(0, a[:, 0])
        for i in range(1, n):
            f = self._factor(i, a[:, i])
            out = (out[:, :, None] * f[:, None, :]).reshape(a.shape[0], -1)
        return out[0] if single else out

    # ------------------------------------------------------------------ casadi
    def symbolic(self, x: Any) -> Any:
        """CasADi expression of xi(x), paper (17).

        Parameters
        ----------
        x : casadi.SX or casadi.MX
            Input vector with ``n`` elements (column or row).

        Returns
        -------
        casadi.SX or casadi.MX
            Column ``(size, 1)``, same rule order as :meth:`__call__`.

        Raises
        ------
        ParameterError
            If ``x`` is not a CasADi SX/MX with ``n`` elements.
        """
        if not isinstance(x, (ca.SX, ca.MX)):
            raise ParameterError(f"x must be a casadi SX or MX vector (got {type(x).__name__})")
        n = self.n_inputs
        if x.numel() != n or not (x.is_column() or x.is_row()):
            raise ParameterError(f"x must be a vector with {n} elements (got shape {x.shape})")
        x = ca.vec(x)
        out = None
        for i in range(n):
            c = ca.DM(self._centres[i].tolist())
            if self._set_widths[i] is not None:  # a width per set (class Notes)
                lo, hi = self._clip[i]
                xc = ca.if_else(x[i] < lo, lo, ca.if_else(x[i] > hi, hi, x[i]))
                w2s = ca.DM((2.0 * self._set_widths[i] ** 2).tolist())
                a = -((xc - c) ** 2) / w2s
                mu = ca.exp(a - ca.mmax(a))
                f = mu / ca.sum1(mu)
                out = f if out is None else ca.kron(out, f)
                continue
            c0 = float(self._centres[i][0])
            w2 = 2.0 * float(self._widths[i]) ** 2
            lo, hi = self._clip[i]
            # exact clip (class Notes); if_else, not fmin/fmax, so that NaN stays NaN
            xc = ca.if_else(x[i] < lo, lo, ca.if_else(x[i] > hi, hi, x[i]))
            # d_j = a_j - a_0 with a_j = -(x_i - c_j)^2 / (2 w^2), written linearly in x_i
            d = (c - c0) * (2.0 * xc - c - c0) / w2
            mu = ca.exp(d - ca.mmax(d))  # the shift cancels exactly in the ratio
            f = mu / ca.sum1(mu)
            out = f if out is None else ca.kron(out, f)
        return out

    @cached_property
    def at_origin(self) -> np.ndarray:
        """xi(0), paper (17) at x = 0 (read-only, shape ``(size,)``): what a controller checks its initial
        estimate at (the IAFC's g-hat(0) > 0); kept, as the basis is a value."""
        return readonly(self(np.zeros(self.n_inputs)))

    @cached_property
    def function(self) -> ca.Function:
        """``casadi.Function(name, [x], [xi])``: x is ``(n, 1)``, xi is ``(size, 1)``."""
        x = ca.SX.sym("x", self.n_inputs)
        return ca.Function(self._name, [x], [self.symbolic(x)], ["x"], [self._name])

    def __repr__(self) -> str:
        cs = ", ".join("[" + ", ".join(f"{v:g}" for v in c) + "]" for c in self._centres)
        if any(sw is not None for sw in self._set_widths):
            ws = ", ".join("[" + ", ".join(f"{v:g}" for v in a) + "]" for a in self.set_widths)
        else:
            ws = ", ".join(f"{v:g}" for v in self._widths)
        return f"FuzzyBasis(centres=[{cs}], widths=[{ws}], name={self._name!r}, size={self.size})"
