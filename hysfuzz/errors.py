"""Exceptions raised by hysfuzz.

Every error a user can meet is a :class:`HysfuzzError`; its subclasses say what kind of thing went wrong.
Messages name the parameter, the value and the rule it broke, e.g. ``c must exceed B (got c=0.3, B=0.345)``.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "HysfuzzError", "ParameterError", "DesignError", "SimulationError", "OutputExistsError", "OutputError",
    "OutputLockedError", "UserCodeError", "StoreError", "IdentificationError",
]


class HysfuzzError(Exception):
    """Base class of every error raised by hysfuzz."""


class ParameterError(HysfuzzError, ValueError):
    """A parameter given by the user breaks a rule (a range, a shape, a type)."""


class DesignError(ParameterError):
    """A design condition fails: k not Hurwitz, Q or P not symmetric positive definite (paper (15), (28))."""


class ImmutableError(ParameterError, AttributeError):
    """An attribute of a frozen design object (plant, controller, scenario, ...) was assigned or deleted.

    Design objects are values; build a changed copy with ``replace(...)``, which computes every derived quantity
    again.
    """


class OutputExistsError(HysfuzzError, FileExistsError):
    """An output file or directory exists and overwriting it was not asked for (``force=False``)."""


class OutputError(HysfuzzError, OSError):
    """An output cannot be written: a folder where a file goes, a read-only folder, a full disk, a symlink loop.

    The message names the path and the operating system's reason (``strerror``), e.g.
    ``cannot write out/a.png: No space left on device``.
    """


class OutputLockedError(OutputError):
    """Another live process is writing the same output folder (its lock file is named in the message)."""


class UserCodeError(HysfuzzError):
    """The user's scenario file or module (``hysfuzz run my_plant.py:build``) failed to load or to build.

    The message is one line naming the file and line of the user's code where the error arose
    (``my_plant.py:12: NameError: name 'ca' is not defined``); the original exception is chained as
    ``__cause__`` (the CLI prints its traceback with ``--debug``).

    Attributes
    ----------
    filename : str or None
        The user's file (None when the error has no frame in it).
    lineno : int or None
        The line in that file.
    """

    def __init__(self, message: str, *, filename: str | None = None, lineno: int | None = None) -> None:
        self.filename = filename
        self.lineno = lineno
        super().__init__(message)


class IdentificationError(HysfuzzError, RuntimeError):
    """An identification (:func:`hysfuzz.identify`) failed: IPOPT did not converge, or an estimate is not a
    valid model. The message names the solver's status and the iterate reached."""


class StoreError(HysfuzzError):
    """A sweep's store file is not one: empty, not SQLite, a foreign database, another schema, or damaged."""


class SimulationError(HysfuzzError, RuntimeError):
    """A closed-loop simulation failed.

    Attributes
    ----------
    time : float
        Simulation time (s) at which the failure was detected.
    state : dict
        The closed-loop state at (or just before) the failure, by name.
    hint : str
        The likely cause and what to change.
    partial : object or None
        The :class:`hysfuzz.SimulationResult` computed up to the failure, or None.
    """

    def __init__(
        self,
        message: str,
        *,
        time: float,
        state: dict[str, Any] | None = None,
        hint: str = "",
        partial: Any = None,
    ) -> None:
        self.time = float(time)
        self.state = dict(state or {})
        self.hint = hint
        self.partial = partial
        parts = [f"{message} at t = {self.time:.6g} s"]
        if self.state:
            parts.append("state: " + ", ".join(f"{k}={_fmt(v)}" for k, v in self.state.items()))
        if hint:
            parts.append("hint: " + hint)
        super().__init__("; ".join(parts))


def _fmt(v: Any) -> str:
    import numpy as np  # here: the errors are imported by `hysfuzz --help`, which needs no numpy

    a = np.asarray(v, dtype=float)
    if a.size == 1:
        return f"{float(a.ravel()[0]):.6g}"
    if a.size > 6:
        return f"[{', '.join(f'{x:.4g}' for x in a.ravel()[:6])}, ...] (|.|max={np.nanmax(np.abs(a)):.4g})"
    return "[" + ", ".join(f"{x:.6g}" for x in a.ravel()) + "]"
