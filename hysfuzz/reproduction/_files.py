"""Atomic file writes, the output checks shared by the runs and the results page, and the generated blocks of
the docs pages.

Every file is written atomically (temporary file in the same folder, then :func:`os.replace`), and every target
is checked before any work starts: an existing file is an :class:`~hysfuzz.errors.OutputExistsError` unless
``force``.
"""

from __future__ import annotations

import io
import re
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


def replace_block(text: str, block: str, begin: str, end: str) -> str:
    """``text`` with what lies between the markers ``begin`` and ``end`` replaced by ``block``.

    The generated parts of the docs pages (tables, sentences) sit between such markers, written by the scripts
    and benchmarks that compute them. Raises ValueError when the page has no ``begin ... end`` block.
    """
    pat = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if not pat.search(text):
        raise ValueError(f"no {begin} ... {end} block in the page")
    return pat.sub(lambda _: f"{begin}\n\n{block}\n{end}", text)
