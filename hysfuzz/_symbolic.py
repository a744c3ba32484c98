"""Dispatch between CasADi symbols and numpy arrays, so a law is written once (house rule)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def scalar_expression(what: str, fn: Any, *symbols: Any, of: str) -> ca.SX:
    """Build a scalar CasADi expression by calling ``fn(*symbols)``, or raise ParameterError naming ``what``.

    ``of`` names the symbols for the message (e.g. ``"x (n x 1) and t"``). A callable that converts symbols to
    floats (``float()`` or numpy on a CasADi symbol gives nan) is caught too.
    """
    from .errors import ParameterError

    try:
        e = fn(*symbols)
        e = e if isinstance(e, ca.SX) else ca.SX(e)
    except Exception as exc:  # the callable must accept CasADi symbols
        raise ParameterError(
            f"{what} must build a CasADi expression from {of}, a scalar (use casadi functions, not numpy ones): {exc}"
        ) from None
    if e.shape != (1, 1):
        raise ParameterError(f"{what} must be scalar (got shape {e.shape})")
    if e.is_constant() and not np.isfinite(float(e)):
        raise ParameterError(
            f"{what} must build a CasADi expression from {of}; it gave the constant {float(e)} "
            "(float() or numpy on a CasADi symbol gives nan: use casadi functions)"
        )
    return e


def is_symbolic(*args: object) -> bool:
    """True when any argument is a CasADi SX, MX or DM."""
    return any(isinstance(a, _CASADI_TYPES) for a in args)


def ops(*args: object):
    """Return the casadi module when any argument is a CasADi type, numpy otherwise.

    The returned namespace provides ``fabs``, ``exp``, ``sign``, ``tanh``, ``sin``, ``cos``, ``sqrt``, ``log``,
    ``fmax``, ``fmin`` (element-wise) and ``if_else``.
    """
    return _CA if is_symbolic(*args) else _NP


class _CaOps:
    fabs = staticmethod(ca.fabs)
    exp = staticmethod(ca.exp)
    sign = staticmethod(ca.sign)
    tanh = staticmethod(ca.tanh)
    sin = staticmethod(ca.sin)
    cos = staticmethod(ca.cos)
    sqrt = staticmethod(ca.sqrt)
    log = staticmethod(ca.log)
    fmax = staticmethod(ca.fmax)
    fmin = staticmethod(ca.fmin)

    @staticmethod
    def if_else(c, a, b):
        return ca.if_else(c, a, b)


class _NpOps:
    fabs = staticmethod(np.abs)
    exp = staticmethod(np.exp)
    sign = staticmethod(np.sign)
    tanh = staticmethod(np.tanh)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    log = staticmethod(np.log)
    fmax = staticmethod(np.maximum)
    fmin = staticmethod(np.minimum)

    @staticmethod
    def if_else(c, a, b):
        return np.where(c, a, b)


_CA = _CaOps()
_NP = _NpOps()
