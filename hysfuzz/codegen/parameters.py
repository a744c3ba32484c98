"""The runtime parameters of an exported controller: which design numbers the C code reads from its instance.

The exported step and law take the design parameters as one input vector ``p`` (packed from the C struct
``<name>_params_t``), so that a controller can be retuned at run time (``<name>_set_params``) without
regenerating the code. The law is not written again: :func:`parametric` asks the controller for its symbolic template
(:meth:`~hysfuzz.controllers.Controller.parametric`, which derives the feedback gains and the ABC's recursion
from the symbols) and calls the template's own :meth:`~hysfuzz.controllers.Controller.step_expressions`.

The fields (C names, in this order):

- every controller: ``Ts`` (s), the sample time the adaptive laws are integrated over when the caller passes
  ``dt = 0`` to ``<name>_step``;
- :class:`~hysfuzz.controllers.IAFC`: ``gamma1``, ``gamma2`` (> 0, (26)-(27)), ``c`` (> 0), ``d`` (>= 0),
  ``beta``, ``band`` (>= 0, the direction detector's dead band), ``width`` (its boundary layer,
  ``0 <= width <= band``), ``k[n]`` (Hurwitz, (15)), ``Pb[n]`` (the last
  column P b of P, (28): its last element > 0), and with a projection ``eps`` (> 0), ``M_f``, ``M_g`` (> 0, when
  set);
- :class:`~hysfuzz.controllers.AdaptiveBackstepping`: ``c[n]``, ``gamma``, ``eta``, ``Gamma[p]`` (> 0) and
  ``robust_eps`` (> 0, with the tanh robust term);
- other controllers: ``Ts`` only (their numbers stay compiled in).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..controllers.backstepping import AdaptiveBackstepping
from ..controllers.base import Controller
from ..controllers.iafc import IAFC
from ..design import lyapunov_P

__all__ = ["Field", "fields", "values", "pack", "parametric", "random_controllers"]

RULES = ("finite", "positive", "nonnegative", "width", "hurwitz", "last_positive", "limit", "dt_max")


@dataclass(frozen=True)
class Field:
    """One runtime parameter: its C name, its length (1 for a scalar) and the rule ``set_params`` checks."""

    name: str
    size: int
    rule: str
    doc: str
    vector: bool = False  #: an array in the C struct (even of length 1)
    packed: bool = True  #: an input of the generated functions (False: read by the wrapper only)


def _iafc_fields(ctrl: IAFC) -> list[Field]:
    n = ctrl.n
    out = [Field("gamma1", 1, "positive", "adaptation gain of theta_f, (26)"),
           Field("gamma2", 1, "positive", "adaptation gain of theta_g, (27)"),
           Field("c", 1, "positive", "slope c of the hysteresis model (3)"),
           Field("d", 1, "nonnegative", "bound d of the hysteresis displacement (Lemma 1)"),
           Field("beta", 1, "finite", "feed-forward gain of (21)"),
           Field("band", 1, "nonnegative", "dead band of the direction detector (units of u)"),
           Field("width", 1, "width", "boundary layer of the direction detector's sign, 0 <= width <= band "
                 "(units of u; 0: the exact sign)"),
           Field("k", n, "hurwitz", "gains k1..kn of the error polynomial (15), Hurwitz", True),
           Field("Pb", n, "last_positive", "P b, the last column of P of (28) (its last element > 0)", True)]
    proj = ctrl.projection
    if proj is not None:
        out.append(Field("eps", 1, "positive", "projection: lower bound of every theta_g,i"))
        if proj.M_f is not None:
            out.append(Field("M_f", 1, "positive", "projection: bound of |theta_f|"))
        if proj.M_g is not None:
            out.append(Field("M_g", 1, "positive", "projection: bound of |theta_g|"))
    return out


def _abc_fields(ctrl: AdaptiveBackstepping) -> list[Field]:
    out = [Field("c", ctrl.n, "positive", "backstepping gains c_1..c_n", True),
           Field("gamma", 1, "positive", "adaptation gain of rho_hat"),
           Field("eta", 1, "positive", "adaptation gain of D_hat"),
           Field("Gamma", ctrl.p, "positive", "adaptation gains of theta_hat", True)]
    if ctrl.robust == "tanh":
        out.append(Field("robust_eps", 1, "positive", "width of the tanh robust term"))
    return out


def fields(ctrl: Controller) -> list[Field]:
    """The runtime parameters of ``ctrl``, ``Ts`` first."""
    out = [Field("Ts", 1, "positive", "sample time (s) used when the caller passes dt = 0")]
    if isinstance(ctrl, IAFC):
        out += _iafc_fields(ctrl)
    elif isinstance(ctrl, AdaptiveBackstepping):
        out += _abc_fields(ctrl)
    return out


def values(ctrl: Controller, sample_time: float) -> dict[str, np.ndarray]:
    """The values of :func:`fields` for ``ctrl`` (each a 1-D array)."""
    v: dict[str, Any] = {"Ts": sample_time}
    if isinstance(ctrl, IAFC):
        v.update(gamma1=ctrl.gamma1, gamma2=ctrl.gamma2, c=ctrl.c, d=ctrl.d, beta=ctrl.beta,
                 band=ctrl.direction_band, width=ctrl.direction_width, k=ctrl.k, Pb=ctrl.P[:, -1])
        if ctrl.projection is not None:
            v.update(eps=ctrl.projection.eps, M_f=ctrl.projection.M_f, M_g=ctrl.projection.M_g)
    elif isinstance(ctrl, AdaptiveBackstepping):
        v.update(c=ctrl.c, gamma=ctrl.gamma, eta=ctrl.eta, Gamma=ctrl.Gamma, robust_eps=ctrl.robust_eps)
    return {f.name: np.asarray(v[f.name], dtype=float).reshape(-1) for f in fields(ctrl)}


def pack(ctrl: Controller, vals: dict[str, np.ndarray]) -> np.ndarray:
    """The vector ``p`` the generated functions take, from :func:`values`."""
    return np.concatenate([np.asarray(vals[f.name], dtype=float).reshape(-1) for f in fields(ctrl)])


#: C field name -> the controller's parametric name (Controller.parametric_shapes), where they differ
_CONTROLLER_NAMES = {"band": "direction_band", "width": "direction_width", "eps": "projection.eps",
                     "M_f": "projection.M_f", "M_g": "projection.M_g"}


def parametric(ctrl: Controller, p: ca.SX) -> Controller:
    """The template :meth:`Controller.parametric` of ``ctrl`` whose runtime parameters are the elements of ``p``.

    ``p`` is laid out as :func:`fields` (``Ts`` first, which the caller uses as the step's sample time); every
    other field is handed to the controller under its parametric name, and the controller derives the rest
    (the IAFC's feedback gains from k, the ABC's recursion from its gains).
    """
    sym: dict[str, ca.SX] = {}
    i = 0
    for f in fields(ctrl):
        if f.name != "Ts":
            sym[_CONTROLLER_NAMES.get(f.name, f.name)] = p[i : i + f.size]
        i += f.size
    return ctrl.parametric(sym)


def random_controllers(ctrl: Controller, sample_time: float, count: int, seed: int = 0
                       ) -> list[tuple[Controller, float]]:
    """``count`` (controller, Ts) pairs: the first ``(ctrl, sample_time)``, the others with every runtime parameter
    scaled by a random factor in [0.5, 2] (c of the IAFC in [0.8, 1.25]), built by ``ctrl.replace(...)``.

    An IAFC gets P from (28) for its new k and a scaled Q (or a scaled P when it was built with P), so that the
    C code's ``Pb`` is the last column of the P the Python controller uses.
    """
    rng = np.random.default_rng(seed)
    out: list[tuple[Controller, float]] = [(ctrl, float(sample_time))]
    f = lambda lo=0.5, hi=2.0, size=None: rng.uniform(lo, hi, size)  # noqa: E731
    while len(out) < count:
        Ts = float(sample_time * f())
        if isinstance(ctrl, IAFC):
            k = ctrl.k * f(size=ctrl.n)
            try:
                P = lyapunov_P(k, (ctrl.Q if ctrl.Q is not None else np.eye(ctrl.n)) * f())
            except Exception:  # a scaled k that is not Hurwitz (n > 2): draw again
                continue
            ch: dict[str, Any] = dict(k=k, Q=None, P=P, gamma1=ctrl.gamma1 * f(), gamma2=ctrl.gamma2 * f(),
                                      c=ctrl.c * f(0.8, 1.25), d=ctrl.d * f(), beta=ctrl.beta * f(),
                                      direction_band=ctrl.direction_band * f())
            ch["direction_width"] = ch["direction_band"] * (ctrl.direction_width / ctrl.direction_band if
                                                            ctrl.direction_band > 0 else 0.0) * f(0.5, 1.0)
            pr = ctrl.projection
            if pr is not None:
                ch["projection"] = dataclasses.replace(pr, eps=pr.eps * f(),
                                           M_f=None if pr.M_f is None else pr.M_f * f(),
                                           M_g=None if pr.M_g is None else pr.M_g * f())
            try:
                out.append((ctrl.replace(**ch), Ts))
            except Exception:  # a draw the constructor refuses (e.g. g-hat(0) <= 0): draw again
                continue
        elif isinstance(ctrl, AdaptiveBackstepping):
            out.append((ctrl.replace(c=ctrl.c * f(size=ctrl.n), gamma=ctrl.gamma * f(), eta=ctrl.eta * f(),
                                     Gamma=ctrl.Gamma * f(size=ctrl.p), robust_eps=ctrl.robust_eps * f()
                                     if ctrl.robust == "tanh" else ctrl.robust_eps), Ts))
        else:
            out.append((ctrl, Ts))
    return out
