"""The sweep's CSV output file: header, rows appended as runs finish, and resume from an existing file.

Everything :func:`hysfuzz.sweep` reads from or writes to its ``out`` file is in this module.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OutputExistsError, ParameterError


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    if isinstance(v, (list, tuple, np.ndarray)):
        return json.dumps(np.asarray(v, dtype=float).tolist())
    return str(v)


def _same(a: str, b: Any) -> bool:
    s = _fmt(b)
    if a == s:
        return True
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    except (TypeError, ValueError):
        return False


def _read_done(path: Path, columns: list[str], plan: list[dict]) -> dict[int, dict[str, str]]:
    """Rows already in ``path`` (resume); repairs a partial last line left by an interruption."""
    raw = path.read_bytes()
    if raw and not raw.endswith(b"\n"):
        cut = raw.rfind(b"\n") + 1
        with open(path, "r+b") as fh:
            fh.truncate(cut)
        raw = raw[:cut]
    if not raw:
        return {}
    reader = csv.reader(io.StringIO(raw.decode()))
    header = next(reader)
    if header != columns:
        raise ParameterError(
            f"{path} was written by a different sweep (columns {header}, expected {columns}); "
            "use another file or force=True to overwrite it"
        )
    done: dict[int, dict[str, str]] = {}
    for rec in reader:
        if len(rec) != len(columns):
            continue
        row = dict(zip(columns, rec, strict=True))
        i = int(row["run"])
        if i >= len(plan) or not all(_same(row[k], v) for k, v in plan[i].items()):
            raise ParameterError(
                f"{path}: run {i} has other parameter values than this sweep's; "
                "use another file or force=True to overwrite it"
            )
        done[i] = row
    return done


def prepare(path: Path, columns: list[str], plan: list[dict], *, resume: bool,
            force: bool) -> dict[int, dict[str, str]]:
    """Start ``path`` (header row) or, to resume, read the rows already in it; ``force`` starts afresh."""
    if path.exists() and (force or not resume):
        if not force:
            raise OutputExistsError(f"{path} exists; pass resume=True to continue it or force=True to overwrite")
        path.unlink()
    if path.exists():
        return _read_done(path, columns, plan)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerow(columns)
    return {}


def append_rows(path: Path, columns: list[str], rows: list[dict[str, Any]]) -> None:
    """Append ``rows`` (one write and flush)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    for row in rows:
        w.writerow([_fmt(row.get(k, "")) for k in columns])
    with open(path, "a", newline="") as fh:
        fh.write(buf.getvalue())
        fh.flush()
