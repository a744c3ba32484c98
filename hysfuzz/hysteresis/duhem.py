r"""The generalised Duhem model (Duhem 1897; Visintin, *Differential Models of Hysteresis*, Springer 1994,
ch. V; Oh and Bernstein, *IEEE Trans. Autom. Control* 50 (2005) 631-645)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from .._symbolic import is_symbolic, ops, scalar_expression
from .._validate import finite_scalar, label, nonnegative, positive
from ..errors import ParameterError
from .backlash import BacklashLike
from .base import HysteresisModel, check_substeps, rk4_in_u

__all__ = ["GeneralizedDuhem"]

Expr = Any


class GeneralizedDuhem(HysteresisModel):
    r"""Generalised Duhem model:

    .. math:: \dot w = f(w, u)\,\dot u_+ - g(w, u)\,\dot u_-, \qquad
              \dot u_\pm = \tfrac{1}{2}(|\dot u| \pm \dot u),

    so w moves with slope :math:`dw/du = f(w, u)` while u rises and :math:`g(w, u)` while it falls.

    Parameters
    ----------
    f, g : callable
        ``f(w, u)`` and ``g(w, u)``: the slopes of the ascending and descending branches (units of w per unit
        of u), written with CasADi operations (``casadi.exp``, ``casadi.tanh``, ...; plain arithmetic is
        fine). They are evaluated once on CasADi symbols; the expressions are what every method uses.
    slope : float, optional
        The c the IAFC should use (``> 0``); the model cannot infer it from f and g. Needed by
        ``IAFC.for_plant``.
    displacement_bound : float, optional
        A bound on ``|w - slope * u|`` on the loops of interest (``>= 0``); needed by ``IAFC.for_plant``.
    substeps : int
        RK4 steps in u per sample of :meth:`exact_step` (see :func:`hysfuzz.hysteresis.base.rk4_in_u`).
    name : str
        Label, used in :meth:`__repr__`.

    Notes
    -----
    State: w itself. Written in u, the model is :math:`dw/du = \tfrac{1+s}{2} f(w, u) + \tfrac{1-s}{2} g(w, u)`
    with :math:`s = \mathrm{sgn}(\dot u)`: rate-independent; :meth:`exact_step` integrates it by RK4 in u.
    For a bounded, counter-clockwise loop one needs f and g positive and the ascending branch below the
    descending one (Oh and Bernstein 2005); these are properties of the user's f and g that the class cannot
    check in general. :meth:`backlash_like` gives the paper's model (2) as an instance.
    """

    n_states = 1
    state_names = ("omega",)

    def __init__(
        self,
        f: Callable[[Expr, Expr], Expr],
        g: Callable[[Expr, Expr], Expr],
        *,
        slope: float | None = None,
        displacement_bound: float | None = None,
        substeps: int = 16,
        name: str = "duhem",
        _extra: dict[str, float] | None = None,
    ) -> None:
        w, u = ca.SX.sym("w"), ca.SX.sym("u")
        exprs = {}
        for nm, fn in (("f", f), ("g", g)):
            if not callable(fn):
                raise ParameterError(f"{nm} must be a callable {nm}(w, u) building a CasADi expression (got {fn!r})")
            e = scalar_expression(nm, fn, w, u, of="w and u")
            exprs[nm] = e
        self._exprs = (exprs["f"], exprs["g"])
        self._f, self._g = (ca.Function(nm, [w, u], [exprs[nm]]) for nm in ("f", "g"))
        self._slope = None if slope is None else positive("slope", slope)
        self._bound = None if displacement_bound is None else nonnegative("displacement_bound", displacement_bound)
        self.substeps = check_substeps(substeps)
        self.name = label("name", name)
        # the constructor numbers of a named family (backlash_like), for parameters and reports only
        self._extra: dict[str, float] = dict(_extra or {})

    @classmethod
    def backlash_like(cls, alpha: float, B: float, c: float, *, substeps: int = 16,
                      alpha_down: float | None = None) -> GeneralizedDuhem:
        r"""The paper's backlash-like model (2) as a Duhem model:
        :math:`f = \alpha(c u - w) + B`, :math:`g = B + \alpha(w - c u)`.

        Indeed (2) reads :math:`\dot w = (\alpha(cu - w) + B)\dot u` for :math:`\dot u > 0` and
        :math:`\dot w = (B - \alpha(cu - w))\dot u` for :math:`\dot u < 0`. With ``alpha_down`` the
        descending branch uses its own rate (an asymmetric loop; ``alpha`` is then the ascending one).
        The parameters are checked by :class:`BacklashLike` (c > B > 0, alpha != 0); slope c and
        displacement bound :math:`(c - B)/\min(|\alpha|, |\alpha_{down}|)` are set.
        """
        BacklashLike(alpha, B, c)  # validates
        a_dn = alpha if alpha_down is None else finite_scalar("alpha_down", alpha_down)
        BacklashLike(a_dn, B, c)
        model = cls(
            lambda w, u: alpha * (c * u - w) + B,
            lambda w, u: B + a_dn * (w - c * u),
            slope=c, displacement_bound=(c - B) / min(abs(alpha), abs(a_dn)), substeps=substeps,
            name="backlash_like_duhem",
            _extra={"alpha": float(alpha), "alpha_down": float(a_dn), "B": float(B), "c": float(c)},
        )
        return model

    def _key_fields(self) -> dict[str, Any]:
        # f and g are user callables: keyed by the CasADi expressions they built, not by identity
        return {**self._init_args, "f": self._exprs[0], "g": self._exprs[1]}

    # -- parameters -----------------------------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, float]:
        """The numbers known to the model (slope, displacement bound, substeps, and any constructor numbers)."""
        out = dict(self._extra)
        if self._slope is not None:
            out["slope"] = self._slope
        if self._bound is not None:
            out["displacement_bound"] = self._bound
        out["substeps"] = float(self.substeps)
        return out

    @property
    def slope(self) -> float:
        """The ``slope`` given to the constructor (ParameterError if none was)."""
        if self._slope is None:
            raise ParameterError(f"{self.name}: give slope=... to GeneralizedDuhem; c cannot be inferred from f, g")
        return self._slope

    @property
    def displacement_bound(self) -> float:
        """The ``displacement_bound`` given to the constructor (ParameterError if none was)."""
        if self._bound is None:
            raise ParameterError(f"{self.name}: give displacement_bound=... to GeneralizedDuhem")
        return self._bound

    # -- the model ----------------------------------------------------------------------------------------------
    def _call(self, F: ca.Function, w: Any, u: Any) -> Any:
        if is_symbolic(w, u):
            return F(w, u)
        w, u = np.broadcast_arrays(np.asarray(w, dtype=float), np.asarray(u, dtype=float))
        out = np.asarray(F.map(max(w.size, 1))(w.reshape(1, -1), u.reshape(1, -1)), dtype=float)
        return out.reshape(w.shape)

    def f(self, w: Any, u: Any) -> Any:
        """Ascending slope f(w, u)."""
        return self._call(self._f, w, u)

    def g(self, w: Any, u: Any) -> Any:
        """Descending slope g(w, u)."""
        return self._call(self._g, w, u)

    def output(self, u: Any, h: Any) -> Any:
        """The output is the state: ``w = h``."""
        return h

    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        r""":math:`f(w, u)\,\dot u_+ - g(w, u)\,\dot u_-`."""
        m = ops(u, udot, h)
        return self.f(h, u) * m.fmax(udot, 0) - self.g(h, u) * m.fmax(-udot, 0)

    def _dw_du(self, u: Any, w: Any, s: Any) -> Any:
        return (1 + s) / 2 * self.f(w, u) + (1 - s) / 2 * self.g(w, u)

    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """RK4 in u of :math:`dw/du` over the monotone step (``substeps`` steps)."""
        return rk4_in_u(self._dw_du, u_prev, u_next, h, self.substeps)

    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        """``[omega0]`` (default ``slope * u0`` when a slope was given, else 0)."""
        u0 = finite_scalar("u0", u0)
        if omega0 is None:
            return np.array([(self._slope or 0.0) * u0])
        return np.array([finite_scalar("omega0", omega0)])

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v:g}" for k, v in self.parameters.items())
        return f"GeneralizedDuhem(name={self.name!r}, {params})"
