"""Worker processes of a local sweep that die with their parent.

:func:`process_pool` makes the ``ProcessPoolExecutor`` of a local sweep. Its initializer, run in each worker,
asks the Linux kernel to send the worker SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG, SIGKILL)``
through :mod:`ctypes`); on other systems, or if that call fails, a daemon thread polls ``os.getppid()`` and
kills the worker when the parent has changed. Either way, a SIGKILL of the sweep's main process leaves no
worker behind.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

__all__ = ["process_pool", "die_with_parent"]

_PR_SET_PDEATHSIG = 1
#: how often the portable fallback looks at the parent (s)
POLL_S = 0.5


def _watch(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(POLL_S)


def die_with_parent(parent: int) -> str:
    """Make this process die when the process ``parent`` does; returns the mechanism used.

    ``"prctl"`` (Linux: the kernel sends SIGKILL) or ``"watch"`` (a thread polling ``os.getppid()``). Either
    way, a parent already gone by the time this runs kills this process at once.
    """
    how = "watch"
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
                how = "prctl"
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the request took effect
        os.kill(os.getpid(), signal.SIGKILL)
    if how == "watch":
        threading.Thread(target=_watch, args=(parent,), daemon=True, name="hysfuzz-parent-watch").start()
    # Ctrl-C goes to the whole process group: the parent handles it (releases its claims and stops the pool)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return how


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` processes that die with this process."""
    return ProcessPoolExecutor(workers, initializer=die_with_parent, initargs=(os.getpid(),))
