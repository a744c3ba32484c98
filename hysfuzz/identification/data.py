"""A logged experiment (t, u, y and optionally measured states), checked before any work."""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..simulation.open_loop import check_input_log

__all__ = ["LogData", "load_log", "as_log"]

#: fewest samples an identification accepts
MIN_SAMPLES = 20


@dataclass(frozen=True)
class LogData:
    """A log: sample times ``t`` (s, evenly sampled), the applied input ``u`` (held over each sample), the
    measured output ``y = x1`` and measured states ``states`` (``{i: x_{i+1}}``, 0-based index i >= 1).

    Built by :func:`as_log` (or :func:`load_log` from a CSV file), which checks every rule: equal lengths,
    finite values, t strictly increasing and evenly sampled, u not constant.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    states: Mapping[int, np.ndarray] = field(default_factory=dict)

    @property
    def Ts(self) -> float:
        """The sample time (s)."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def N(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def reversals(self) -> int:
        """How many times u changes direction (the hysteresis loop is excited only by reversals)."""
        d = np.diff(self.u)
        s = np.sign(d[d != 0])
        return int(np.count_nonzero(s[1:] != s[:-1]))


def _vector(name: str, v: Any, n: int | None) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be an array of numbers (got {type(v).__name__})") from None
    if a.ndim != 1:
        raise ParameterError(f"{name} must be a one-dimensional array of samples (got shape {a.shape})")
    if n is not None and a.size != n:
        raise ParameterError(f"{name} must have as many samples as t (got {a.size}, t has {n})")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ParameterError(f"{name} must be finite (got {a[bad[0]]} at sample {bad[0]}; {bad.size} such samples)")
    return a


def as_log(data: Any) -> LogData:
    """``data`` as a checked :class:`LogData`.

    Parameters
    ----------
    data : LogData, mapping or path
        A LogData; a mapping with keys ``t``, ``u``, ``y`` and optionally ``x2``, ``x3``, ... (measured
        states); or the path of a CSV file (:func:`load_log`).

    Raises
    ------
    ParameterError
        Naming the column and the rule broken (lengths differ, NaN, t not increasing or not evenly sampled,
        constant u, too few samples).
    """
    if isinstance(data, (str, os.PathLike)):
        return load_log(data)
    if isinstance(data, LogData):
        data = {"t": data.t, "u": data.u, "y": data.y, **{f"x{i + 1}": v for i, v in data.states.items()}}
    if not isinstance(data, Mapping):
        raise ParameterError(f"data must be a mapping with keys t, u, y (or a CSV path); got {type(data).__name__}")
    missing = [k for k in ("t", "u", "y") if k not in data]
    if missing:
        raise ParameterError(f"data must have the columns t, u, y (missing {', '.join(missing)})")
    extra = sorted(set(data) - {"t", "u", "y"})
    states: dict[int, np.ndarray] = {}
    t = _vector("t", data["t"], None)
    for k in extra:
        if not (k.startswith("x") and k[1:].isdigit() and int(k[1:]) >= 2):
            raise ParameterError(f"data has an unknown column {k!r} (the columns are t, u, y and x2, x3, ...)")
        states[int(k[1:]) - 1] = _vector(k, data[k], t.size)
    u = _vector("u", data["u"], t.size)
    y = _vector("y", data["y"], t.size)
    if t.size < MIN_SAMPLES:
        raise ParameterError(f"t must have at least {MIN_SAMPLES} samples (got {t.size})")
    t, u, _ = check_input_log(t, u)
    if np.ptp(u) == 0:
        raise ParameterError(f"u must not be constant (u = {u[0]:g} throughout): a constant input excites nothing")
    return LogData(t=t, u=u, y=y, states=states)


def load_log(path: str | os.PathLike) -> LogData:
    """Read a CSV log with a header row ``t,u,y[,x2,...]`` (one sample a row) and check it (:func:`as_log`)."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ParameterError(f"cannot read the log {os.fspath(path)!r}: {exc.strerror or exc}") from None
    if not rows:
        raise ParameterError(f"the log {os.fspath(path)!r} is empty")
    head = [h.strip() for h in rows[0]]
    cols: dict[str, list[float]] = {h: [] for h in head}
    if len(cols) != len(head):
        raise ParameterError(f"the log {os.fspath(path)!r} repeats a column name ({head})")
    for i, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(head):
            raise ParameterError(f"{os.fspath(path)}:{i}: {len(row)} values, the header has {len(head)} columns")
        for h, v in zip(head, row, strict=True):
            try:
                cols[h].append(float(v))
            except ValueError:
                raise ParameterError(f"{os.fspath(path)}:{i}: column {h} is not a number ({v!r})") from None
    return as_log(cols)
