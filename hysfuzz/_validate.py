"""Small validation helpers shared by every entry point (they raise :class:`ParameterError`)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from .errors import ParameterError


def _not_a_number(value: object) -> object | None:
    """The first bool or string in ``value`` (a scalar, an array or nested sequences), else None.

    ``numpy.asarray([True, 2.0], dtype=float)`` is ``[1.0, 2.0]``: a bool hides inside a list of numbers, so the
    elements are looked at, not only the converted array.
    """
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "bSU":
            return value.flat[0] if value.size else value
        if value.dtype.kind != "O":
            return None
        value = value.ravel().tolist()
    if isinstance(value, (list, tuple)):
        for e in value:
            bad = _not_a_number(e)
            if bad is not None:
                return bad
    return None


def real_number(name: str, value: object) -> float:
    """Return ``value`` as a float (inf and NaN kept) or raise ParameterError naming ``name``.

    A bool (``True`` is not the number 1 here) and a string (``"2"``) are refused: a parameter is a number. Every
    numeric check of this module starts here, so every numeric parameter refuses them alike.
    """
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ParameterError(f"{name} must be a real number (got {value!r} of type {type(value).__name__})")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number (got {value!r})") from None


def real_array(name: str, value: object) -> np.ndarray:
    """Return ``value`` as a float array of any shape (inf and NaN kept) or raise ParameterError naming ``name``.

    Refuses bools and strings anywhere in it (``[True, 1.0]``, ``numpy.array([True])``, ``"1"``), like
    :func:`real_number`.
    """
    bad = _not_a_number(value)
    if bad is not None:
        raise ParameterError(f"{name} must hold real numbers (got {bad!r} of type {type(bad).__name__} in "
                             f"{name}={value!r})")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must hold real numbers (got {value!r})") from None


def finite_scalar(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise ParameterError naming ``name`` (bools, strings refused)."""
    v = real_number(name, value)
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite (got {v})")
    return v


def positive_or_inf(name: str, value: object) -> float:
    """Return a bound as a float > 0, ``inf`` meaning none (NaN, bools and strings refused)."""
    try:
        v = real_number(name, value)
    except ParameterError:
        raise ParameterError(f"{name} must be a positive number or inf for none (got {name}={value!r})") from None
    if math.isnan(v) or v <= 0:
        raise ParameterError(f"{name} must be a positive number or inf for none (got {name}={value!r})")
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
    """Return ``value`` as a 1-D finite float array (of length ``size`` if given); bools, strings refused."""
    a = real_array(name, value)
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
    """Return ``value`` as a finite 2-D float array (of ``shape`` if given); bools, strings refused."""
    a = real_array(name, value)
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


def label(name: str, value: object, *, optional: bool = False) -> str | None:
    """Return a name or description given as a string, or raise ParameterError naming ``name`` (``name=5``).

    ``optional``: None is allowed (and returned), meaning the default.
    """
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise ParameterError(f"{name} must be a string (got {value!r} of type {type(value).__name__})")
    return value
