"""Reference signals y_m(t) and their derivatives (paper (13), (20): y_m, ..., y_m^(n))."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from ._frozen import Frozen
from ._symbolic import scalar_expression
from ._validate import label
from .errors import ParameterError

__all__ = ["Reference", "sinusoid"]


class Reference(Frozen):
    r"""A reference trajectory :math:`y_m(t)` with as many time derivatives as a controller needs.

    Parameters
    ----------
    fn : callable, optional
        ``fn(t)`` builds :math:`y_m` from a CasADi scalar symbol ``t`` (use ``casadi`` functions, e.g.
        ``lambda t: 0.5 * casadi.sin(2.3 * t)``); its derivatives are formed symbolically by CasADi.
    derivatives : sequence of callables, optional
        Instead of ``fn``: ``[y_m, y_m', ..., y_m^(m)]``, each a callable of a CasADi symbol ``t``; then at
        most ``m`` derivatives are available and asking for more is an error.
    name : str
        A label for plots and reports, e.g. ``"0.5 sin(2.3 t)"``.

    Notes
    -----
    The IAFC law (20) of an n-th order plant needs :math:`y_m^{(n)}` and the error vector needs
    :math:`y_m, \dots, y_m^{(n-1)}`: so a reference for an order-n plant must give n derivatives.

    A reference is an immutable value (:class:`hysfuzz._frozen.Frozen`); :attr:`key` hashes the
    serialisation of the CasADi expressions the callables built (never their identity) and the name.
    """

    def __init__(
        self,
        fn: Callable[[Any], Any] | None = None,
        *,
        derivatives: Sequence[Callable[[Any], Any]] | None = None,
        name: str = "y_m",
    ) -> None:
        if (fn is None) == (derivatives is None):
            raise ParameterError("Reference needs exactly one of fn or derivatives")
        self.name = label("name", name)
        self._t = ca.SX.sym("t")
        if fn is not None:
            if not callable(fn):
                raise ParameterError(f"fn must be callable (got {fn!r})")
            self._exprs = [self._build("fn", fn)]
            self._max_order: int | None = None
        else:
            derivatives = list(derivatives or [])
            if not derivatives or not all(callable(d) for d in derivatives):
                raise ParameterError("derivatives must be a non-empty list of callables of t")
            self._exprs = [self._build(f"derivatives[{i}]", d) for i, d in enumerate(derivatives)]
            self._max_order = len(self._exprs) - 1

    def _key_fields(self) -> dict[str, Any]:
        kind = "fn" if self._max_order is None else "derivatives"
        return {kind: list(self._exprs), "name": self.name}

    def _build(self, what: str, fn: Callable[[Any], Any]) -> ca.SX:
        return scalar_expression(f"reference {what}", fn, self._t, of="a symbol t")

    @property
    def max_order(self) -> int | None:
        """Highest derivative available (None: unlimited, formed by CasADi)."""
        return self._max_order

    def expressions(self, order: int, t: Any | None = None) -> list[Any]:
        """``[y_m, ..., y_m^(order)]`` as CasADi expressions of ``t`` (a new symbol or expression).

        Raises
        ------
        ParameterError
            When fewer than ``order`` derivatives were given.
        """
        if order < 0:
            raise ParameterError(f"order must be non-negative (got {order})")
        if self._max_order is not None and order > self._max_order:
            raise ParameterError(
                f"reference {self.name!r} gives {self._max_order} derivatives but {order} are needed "
                f"(an order-{order} plant needs y_m, ..., y_m^({order}))"
            )
        exprs = list(self._exprs)
        while len(exprs) <= order:
            exprs.append(ca.jacobian(exprs[-1], self._t))
        exprs = exprs[: order + 1]
        if t is None:
            return exprs
        f = ca.Function("ref", [self._t], exprs)
        return list(f(t)) if order > 0 else [f(t)]

    def function(self, order: int) -> ca.Function:
        """CasADi Function ``t -> r`` with ``r = [y_m, ..., y_m^(order)]`` as one column."""
        # dense: a constant reference has structurally zero derivatives, and every consumer (the compiled loop,
        # the generated C code) reads r as a plain array of order + 1 numbers
        return ca.Function("reference", [self._t], [ca.densify(ca.vertcat(*self.expressions(order)))], ["t"], ["r"])

    def __call__(self, t: Any, order: int = 0) -> np.ndarray:
        """Numeric values: shape ``(order + 1, N)`` for ``N`` times (``(order + 1,)`` for a scalar t)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        f = self.function(order)
        out = np.asarray(f.map(tt.size)(tt.reshape(1, -1)))
        return out[:, 0] if np.ndim(t) == 0 else out

    def __repr__(self) -> str:
        return f"Reference({self.name!r})"


def sinusoid(amplitude: float, omega: float, phase: float = 0.0, offset: float = 0.0) -> Reference:
    r"""The reference :math:`y_m = A \sin(\omega t + \phi) + y_0` used by all three examples of the paper.

    Parameters
    ----------
    amplitude : float
        A (units of y).
    omega : float
        Angular frequency (rad/s).
    phase : float
        Phase (rad).
    offset : float
        Constant offset (units of y).
    """
    name = f"{amplitude:g} sin({omega:g} t{'' if phase == 0 else f' + {phase:g}'})"
    if offset:
        name += f" + {offset:g}"
    return Reference(lambda t: amplitude * ca.sin(omega * t + phase) + offset, name=name)
