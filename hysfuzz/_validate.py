"""Small validation helpers shared by every entry point (they raise :class:`ParameterError`)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from .errors import ParameterError


def finite_scalar(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise ParameterError naming ``name``.

    A bool (``True`` is not the number 1 here) and a string (``"2"``) are refused: a parameter is a number.
    """
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ParameterError(f"{name} must be a real number (got {value!r} of type {type(value).__name__})")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number (got {value!r})") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite (got {v})")
    return v


def positive(name: str, value: object) -> float:
    """Return ``value`` as a finite float > 0 or raise ParameterError."""
    v = finite_scalar(name, value)
    if v <= 0:
        raise ParameterError(f"{name} must be positive (got {name}={v:g})")
    return v


def nonnegative(name: str, value: object) -> float:
    """Return ``value`` as a finite float >= 0 or raise ParameterError."""
    v = finite_scalar(name, value)
    if v < 0:
        raise ParameterError(f"{name} must be non-negative (got {name}={v:g})")
    return v


def finite_vector(name: str, value: object, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a 1-D finite float array (of length ``size`` if given)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a vector of real numbers (got {value!r})") from None
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1:
        raise ParameterError(f"{name} must be one-dimensional (got shape {a.shape})")
    if size is not None and a.size != size:
        raise ParameterError(f"{name} must have length {size} (got length {a.size})")
    if not np.isfinite(a).all():
        raise ParameterError(f"{name} must be finite (got {a.tolist()})")
    return a


def finite_matrix(name: str, value: object, shape: Sequence[int] | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array (of ``shape`` if given)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a matrix of real numbers (got {value!r})") from None
    if a.ndim != 2:
        raise ParameterError(f"{name} must be a 2-D matrix (got shape {a.shape})")
    if shape is not None and a.shape != tuple(shape):
        raise ParameterError(f"{name} must have shape {tuple(shape)} (got {a.shape})")
    if not np.isfinite(a).all():
        raise ParameterError(f"{name} must be finite")
    return a


def positive_integer(name: str, value: object) -> int:
    """Return ``value`` as an int >= 1: any integer type (``numbers.Integral``, e.g. ``numpy.int64``), not bool."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or int(value) < 1:
        raise ParameterError(f"{name} must be a positive integer (got {name}={value!r})")
    return int(value)


def horizon(name: str, value: object) -> float:
    """Return a simulation horizon (s) as a finite float > 0; bools and strings are refused (``T=True``, ``"2"``)."""
    return positive(name, value)
