"""Atomic file writes shared by every module that saves something the user asked for.

A file is written into a hidden temporary file in the same folder (``.hysfuzz-tmp-<pid>-<name>.*``) and
renamed over the target with :func:`os.replace`, so the target is either the old file or the complete new
one, never half-written; an existing target is not overwritten unless ``force``. A temporary file left by a
process that died (SIGKILL) is removed by the next write into the same folder (:func:`hysfuzz._preflight.clean_stale`).
An OS error while writing (a read-only folder, a full disk) is one :class:`~hysfuzz.errors.OutputError` naming the
path and the reason.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ._preflight import TMP_PREFIX, check_file, clean_stale, os_error
from .errors import HysfuzzError, OutputExistsError

__all__ = ["atomic_write", "refuse_existing"]


def refuse_existing(path: str | os.PathLike, force: bool) -> Path:
    """``path`` as a Path; OutputExistsError when it exists and ``force`` is False."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; pass force=True to overwrite it")
    return path


def atomic_write(
    path: str | os.PathLike, write: Callable[[IO[Any]], Any], *, binary: bool = True, force: bool = True
) -> Path:
    """Write ``path`` atomically: ``write(fh)`` fills a temporary file that then replaces ``path``.

    Parameters
    ----------
    path : path-like
        The target; its folder is created if needed.
    write : callable
        Called with the open temporary file (binary unless ``binary=False``).
    binary : bool
        Open the temporary file in binary mode.
    force : bool
        Overwrite an existing ``path`` (else :class:`OutputExistsError`, before anything is written).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is False.
    OutputError
        ``path`` cannot be written (a folder where the file goes, a file where a folder goes, permissions,
        a full disk): one line with the path and the reason; nothing is left under ``path``.
    """
    path = check_file(path, name=None, force=force)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        clean_stale(path.parent)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f"{TMP_PREFIX}{os.getpid()}-{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            write(fh)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the permissions open() would
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, HysfuzzError):
            raise os_error(exc, path) from None
        raise
    return path


def json_ready(obj: Any) -> Any:
    """``obj`` with every non-finite float (NaN, inf) replaced by None and numpy scalars/arrays made Python.

    A missing number is ``null`` in the JSON; the record it belongs to carries a ``status``/``message`` saying why.
    """
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON (``allow_nan=False``) of :func:`json_ready` ``(obj)``: never a bare NaN or Infinity."""
    import json

    return json.dumps(json_ready(obj), allow_nan=False, **kwargs)
