"""How a number is written in the text a verb prints: one place for a missing value, an infinity and a NaN.

Every plain-text summary (``hysfuzz run``, ``design``, ``codegen``, ``reproduce``, ``study``; the tables of
:mod:`hysfuzz.reproduction` and :mod:`hysfuzz.study`) writes its numbers with :func:`num` and its bounds with
:func:`bound`, so that a value that is absent is a word, never a crash on ``format(None, ...)`` and never a number
it is not:

* ``None`` (not computed, not given) is the caller's word for it (``missing``: "n/a", "not given", ...);
* ``inf`` / ``-inf`` are written ``inf`` / ``-inf``; for a bound (:func:`bound`) an absent or infinite bound is
  ``none``;
* ``NaN`` is written ``NaN`` (or the caller's label, ``nan=``): a number that could not be computed is labelled
  as such, never printed as a value;
* anything that is not a real number (a bool, a string, an array) is a ``TypeError``: a programming error, not
  something to print.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["num", "bound", "complex_num"]


def _real(v: object, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise TypeError(f"{what} must be a real number or None (got {type(v).__name__}: {v!r})")
    return float(v)


def num(v: float | None, spec: str = ".4g", *, missing: str = "n/a", nan: str = "NaN", width: int = 0) -> str:
    """``v`` written with the format ``spec``; ``None`` as ``missing``, ``NaN`` as ``nan``, infinities as ``inf``.

    Parameters
    ----------
    v : float, int or None
        The number (numpy scalars too).
    spec : str
        A format specification of a float (``".4e"``, ``"g"``, ``".3f"``), without a width.
    missing : str
        What ``None`` means here ("n/a", "not given", "-").
    nan : str
        The label of a NaN (a number that could not be computed): "NaN", or the table's word for it ("n/a").
    width : int
        Right-align the result in this many characters (0: no padding), for tables.
    """
    if v is None:
        text = missing
    else:
        x = _real(v, "v")
        if math.isnan(x):
            text = nan
        elif math.isinf(x):
            text = "inf" if x > 0 else "-inf"
        else:
            text = format(x, spec)
    return f"{text:>{width}}" if width else text


def bound(v: float | None, spec: str = "g") -> str:
    """A bound (a saturation ``u_max``, a rate limit): ``none`` when it is absent (``None``) or infinite.

    A NaN bound is written ``NaN`` (no bound is ever NaN; if one is, it is shown, not hidden as "none").
    """
    if v is not None and math.isinf(_real(v, "bound")) and v > 0:
        return "none"
    return num(v, spec, missing="none")


def complex_num(z: complex, spec: str = ".6g") -> str:
    """A complex number (a pole) as ``re`` or ``re + im j`` / ``re - im j``, each part written by :func:`num`."""
    z = complex(z)
    if z.imag == 0:
        return num(z.real, spec)
    return f"{num(z.real, spec)} {'+' if z.imag > 0 else '-'} {num(abs(z.imag), spec)}j"
