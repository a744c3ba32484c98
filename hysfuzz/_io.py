"""Atomic file writes shared by every module that saves something the user asked for.

A file is written into a temporary file in the same folder and renamed over the target with :func:`os.replace`,
so the target is either the old file or the complete new one, never half-written; an existing target is not
overwritten unless ``force``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from .errors import OutputExistsError

__all__ = ["atomic_write", "refuse_existing"]


def refuse_existing(path: str | os.PathLike, force: bool) -> Path:
    """``path`` as a Path; OutputExistsError when it exists and ``force`` is False."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; pass force=True (CLI: --force) to overwrite it")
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
    """
    path = refuse_existing(path, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            write(fh)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the permissions open() would
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
