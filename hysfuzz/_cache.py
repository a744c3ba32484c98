"""A bounded, thread-safe memo of checks and derived values (the design checks a sweep repeats for every run).

Used where a value depends only on its key (the bytes of the arrays it is computed from, or a serialisation):
:func:`hysfuzz.design.error_poles`, :func:`hysfuzz.design.check_lyapunov` and the Assumption 1 grid check of
:mod:`hysfuzz.scenario`. The least recently used entry goes first once ``maxsize`` is reached, so memory stays
bounded however many runs a sweep makes. Callers keep only results they may hand out again (copies of arrays).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Hashable
from typing import Any

__all__ = ["BoundedCache"]


class BoundedCache:
    """At most ``maxsize`` entries, least recently used dropped first; every method holds one lock."""

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be at least 1 (got {maxsize})")
        self.maxsize = int(maxsize)
        self._entries: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()

    def lookup(self, key: Hashable) -> tuple[bool, Any]:
        """``(True, value)`` for a kept key (now the most recently used), ``(False, None)`` otherwise."""
        with self._lock:
            if key not in self._entries:
                return False, None
            self._entries.move_to_end(key)
            return True, self._entries[key]

    def store(self, key: Hashable, value: Any) -> None:
        """Keep ``value`` under ``key``, dropping the least recently used entries beyond ``maxsize``."""
        with self._lock:
            self._entries[key] = value
            self._entries.move_to_end(key)
            while len(self._entries) > self.maxsize:
                self._entries.popitem(last=False)

    def values(self) -> list[Any]:
        """The kept values, least recently used first."""
        with self._lock:
            return list(self._entries.values())

    def clear(self) -> None:
        """Forget every entry."""
        with self._lock:
            self._entries.clear()

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)
