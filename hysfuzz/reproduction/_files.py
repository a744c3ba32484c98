"""Atomic file writes and the output checks shared by the runs and the results page.

Every file is written atomically (temporary file in the same folder, then :func:`os.replace`), and every target
is checked before any work starts: an existing file is an :class:`~hysfuzz.errors.OutputExistsError` unless
``force``.
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .._io import atomic_write
from ..errors import OutputExistsError

#: dots per inch of the PNG figures (small files for the docs)
DPI = 90


def _atomic_write(path: Path, data: bytes) -> Path:
    return atomic_write(path, lambda fh: fh.write(data))


def _save_figure(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return _atomic_write(path, buf.getvalue())


def _refuse_existing(paths: Iterable[Path], force: bool) -> None:
    if force:
        return
    existing = [str(p) for p in paths if p.exists()]
    if existing:
        more = f" (and {len(existing) - 1} more)" if len(existing) > 1 else ""
        raise OutputExistsError(f"{existing[0]} exists{more}; pass force=True to overwrite")
