"""A process-wide tri-state setting (None, True or False) whose change can be undone by a ``with`` block.

Used by ``hysfuzz.simulation.use_compiled_loop`` and ``hysfuzz.simulation.batched.use_batched_loop``.
"""

from __future__ import annotations

from ..errors import ParameterError


class Setting:
    """One setting: ``set`` changes it at once and returns a context manager that restores the previous value."""

    def __init__(self) -> None:
        self.value: bool | None = None

    def set(self, flag: bool | None) -> _Restore:
        """Set ``flag`` (True, False or None; anything else is a ParameterError)."""
        if flag is not None and not isinstance(flag, bool):
            raise ParameterError(f"flag must be True, False or None (got {flag!r})")
        previous, self.value = self.value, flag
        return _Restore(self, previous)


class _Restore:
    """Returned by ``Setting.set``: as a context manager, restores the previous value on exit."""

    def __init__(self, setting: Setting, previous: bool | None) -> None:
        self.setting, self.previous = setting, previous

    def __enter__(self) -> _Restore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.setting.value = self.previous
