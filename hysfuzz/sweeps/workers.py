"""Worker processes of a local sweep that die with their parent, and the Dask client of a remote one.

:func:`process_pool` makes the ``ProcessPoolExecutor`` of a local sweep. Its initializer, run in each worker,
asks the Linux kernel to send the worker SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG, SIGKILL)``
through :mod:`ctypes`); on other systems, or if that call fails, a daemon thread polls ``os.getppid()`` and
kills the worker when the parent has changed. Either way, a SIGKILL of the sweep's main process leaves no
worker behind.

:func:`dask_client` connects to a ``dask.distributed`` scheduler after :func:`probe_scheduler` has checked,
within a timeout, that what answers at a ``tcp://HOST:PORT`` address speaks Dask's protocol: a Dask scheduler
speaks first (its handshake, a frame of Dask's TCP framing), so nothing listening, a silent service, an HTTP
server or anything else is one line saying what answered, instead of the client's own failure (a hang, or
"Unable to allocate 3.07 EiB" when it reads an HTTP reply as a frame length).
"""

from __future__ import annotations

import ctypes
import os
import signal
import socket
import struct
import sys
import threading
import time
import urllib.parse
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from ..errors import ParameterError

__all__ = ["process_pool", "die_with_parent", "probe_scheduler", "dask_client"]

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


def _dask_frames(head: bytes) -> bool:
    """True if ``head`` starts like a message of Dask's TCP framing: a little-endian uint64 byte count of the
    message, then its uint64 frame count (a handshake: a few frames of a few hundred bytes)."""
    if len(head) < 16:
        return False
    size, frames = struct.unpack("<QQ", head[:16])
    return 16 <= size < 2**30 and 1 <= frames < 1024


def probe_scheduler(address: str, timeout: float = 5.0, *, name: str = "scheduler") -> None:
    """Check that a Dask scheduler answers at ``address`` (``tcp://HOST:PORT`` or ``HOST:PORT``) within
    ``timeout`` seconds (to connect, then again for its first bytes). Other protocols (``tls://``, ``ucx://``,
    ``inproc://``) are left to Dask.

    Raises
    ------
    ParameterError
        One line naming ``name``, the address and what answered: nothing (refused, unreachable, timed out), a
        service that waits for its client (an HTTP server: its status line), or bytes that are not Dask's.
    """
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme != "tcp":
        return
    try:
        u = urllib.parse.urlsplit("//" + rest)
        host, port = u.hostname, u.port
    except ValueError:
        host = port = None
    if not host or port is None:
        raise ParameterError(f"{name}={address!r} is not a scheduler address: give tcp://HOST:PORT "
                             "(e.g. tcp://127.0.0.1:8786)")
    where = f"{host}:{port}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise ParameterError(f"{name}: nothing answered at {where} within {timeout:g} s (no Dask scheduler "
                             "reachable there)") from None
    except OSError as exc:
        raise ParameterError(f"{name}: nothing listens at {where} ({exc.strerror or exc}): no Dask scheduler "
                             "there") from None
    with sock:
        sock.settimeout(timeout)
        try:
            head = sock.recv(64)  # a Dask scheduler speaks first: its handshake
        except TimeoutError:
            head = None
        except OSError as exc:
            raise ParameterError(f"{name}: the connection to {where} failed ({exc.strerror or exc}): not a "
                                 "Dask scheduler") from None
        if head is None:
            try:  # silent: is it a web server? (a Dask dashboard, a proxy, ...)
                sock.sendall(b"HEAD / HTTP/1.0\r\n\r\n")
                reply = sock.recv(200)
            except OSError:
                reply = b""
            if reply.startswith(b"HTTP/"):
                line = reply.split(b"\r\n", 1)[0].decode("latin-1")
                what = f"an HTTP server answered ({line!r})"
            else:
                what = f"a service answered that waits for its client to speak (silent for {timeout:g} s)"
            raise ParameterError(f"{name}: {what} at {where}, not a Dask scheduler (which speaks first); "
                                 "give the scheduler's address (dask scheduler prints it, default port 8786)")
        if not head:
            raise ParameterError(f"{name}: the service at {where} closed the connection at once: not a Dask "
                                 "scheduler")
        if not _dask_frames(head):
            raise ParameterError(f"{name}: the service at {where} answered {head[:32]!r}, not a Dask scheduler")


def dask_client(address: str, timeout: float = 10.0, *, name: str = "scheduler") -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``, after :func:`probe_scheduler`.

    Raises
    ------
    ParameterError
        dask.distributed is not installed, :func:`probe_scheduler` refuses the address, or the client fails to
        connect (one line with its reason).
    """
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError(f"{name} needs dask.distributed (pip install 'dask[distributed]')") from None
    probe_scheduler(address, min(timeout, 5.0), name=name)
    try:
        return Client(address, timeout=timeout)
    except Exception as exc:  # whatever the client raises (OSError, TimeoutError, a protocol error): one line
        raise ParameterError(f"{name}: cannot connect to the Dask scheduler at {address!r} "
                             f"({type(exc).__name__}: {' '.join(str(exc).split())})") from None
