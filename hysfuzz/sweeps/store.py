"""The sweep's store of record: one SQLite file (stdlib :mod:`sqlite3`, WAL journal) per sweep.

Where it lives
--------------
``sweep(..., out="a.csv")`` keeps its store beside the export, ``a.sweep.sqlite`` (with SQLite's ``-wal`` and
``-shm`` files while it is open); ``store=`` puts it anywhere. The CSV (or Parquet) file is an export of the
store, written atomically when the sweep ends or is interrupted; an export that is the store (the same file by
any spelling: a relative or absolute path, a symlink, a hard link) or is named like one (``.sqlite``) is refused
(:func:`check_export`).

Integrity
---------
On opening, and again before every export, the store's runs must be exactly the runs of its specification: run
numbers 0..n-1, each once, each with the specification's parameters, no run of another sweep
(:meth:`Store.verify`); a store that does not match (a run deleted, a run inserted, parameters edited) is a
:class:`~hysfuzz.errors.StoreError` naming the file and the first mismatch.

Errors
------
Every :mod:`sqlite3` error (a read-only file, a full disk, a lock held longer than :data:`BUSY_S`, a file that
is not a database, a missing table or column) and every damaged content (parameters that are not JSON) is
turned, in this module only, into one :class:`~hysfuzz.errors.StoreError` naming the file and the cause.

Schema (version :data:`SCHEMA_VERSION`)
---------------------------------------
``meta(key, value)``
    ``schema = hysfuzz-sweep-store``, ``version``, ``created_by`` (the hysfuzz version).
``sweep(sweep_id PRIMARY KEY, spec, columns, n_runs, created)``
    One row: the specification hash, the specification (JSON), the table's columns (JSON) and the run count.
``runs(sweep_id, run, params, state, owner, claimed_at, status, error, mse, mse_after, max_abs_e, max_abs_u,
wall_s, resolved, finished_at, PRIMARY KEY (sweep_id, run))``
    One row per run of the plan, inserted with the store: ``state`` is ``todo``, ``claimed`` (by ``owner``,
    ``host:pid:token``) or ``done``; ``params`` the run's swept values and ``resolved`` the full parameter set
    it ran with (JSON).
``owners(owner PRIMARY KEY, host, pid, heartbeat)``
    Writers and the time they last wrote, for the claims of writers on other hosts.

Writers
-------
Any number of processes, threads (one :class:`Store` each) or a Dask client share one store: a writer claims
runs in one ``BEGIN IMMEDIATE`` transaction (``todo -> claimed``), and a result is written only over a run
that is not ``done``, so no run is lost or done twice. A claim whose owner is gone (a process on this host that
no longer exists, or a writer on another host silent for :data:`LEASE_S`) goes back to ``todo`` when a writer
opens the store or waits for the last runs.

Query it with ``sqlite3``::

    sqlite3 a.sweep.sqlite "select run, status, mse from runs where state = 'done' order by mse limit 5"
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import socket
import sqlite3
import tempfile
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from .._preflight import os_error, pid_alive
from ..errors import HysfuzzError, OutputExistsError, ParameterError, StoreError

__all__ = ["Store", "SCHEMA", "SCHEMA_VERSION", "LEASE_S", "BUSY_S", "store_path", "spec_diff", "check_export",
           "same_path"]

SCHEMA = "hysfuzz-sweep-store"
SCHEMA_VERSION = 1
#: a claim of a writer on another host is stale after this long without a write from it (s)
LEASE_S = 600.0
#: how long a writer waits for another writer's lock on the store before it reports the store locked (s)
BUSY_S = 60.0
_SQLITE_MAGIC = b"SQLite format 3\x00"
_RESULT_COLS = ("status", "error", "mse", "mse_after", "max_abs_e", "max_abs_u", "wall_s", "resolved")
_RUNS_COLS = ("sweep_id", "run", "params", "state", "owner", "claimed_at", *_RESULT_COLS, "finished_at")
_DDL = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE sweep (sweep_id TEXT PRIMARY KEY, spec TEXT NOT NULL, columns TEXT NOT NULL,
                    n_runs INTEGER NOT NULL, created REAL NOT NULL);
CREATE TABLE runs (sweep_id TEXT NOT NULL REFERENCES sweep(sweep_id), run INTEGER NOT NULL,
                   params TEXT NOT NULL, state TEXT NOT NULL DEFAULT 'todo'
                   CHECK (state IN ('todo', 'claimed', 'done')),
                   owner TEXT, claimed_at REAL, status TEXT, error TEXT, mse REAL, mse_after REAL,
                   max_abs_e REAL, max_abs_u REAL, wall_s REAL, resolved TEXT, finished_at REAL,
                   PRIMARY KEY (sweep_id, run));
CREATE INDEX runs_state ON runs (sweep_id, state, run);
CREATE TABLE owners (owner TEXT PRIMARY KEY, host TEXT NOT NULL, pid INTEGER NOT NULL, heartbeat REAL NOT NULL);
"""
#: the sessions of this process that are still running (claims of a finished session of this process are stale)
_ACTIVE: set[str] = set()
_HOST = socket.gethostname()


def store_path(out: str | os.PathLike | None, store: str | os.PathLike | None) -> Path | None:
    """Where the store of a sweep lives: ``store``, else ``<out without suffix>.sweep.sqlite`` beside ``out``;
    None without either (an in-memory store)."""
    if store is not None:
        return Path(store)
    if out is None:
        return None
    p = Path(out)
    return p.with_name(p.stem + ".sweep.sqlite")


def same_path(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True if ``a`` and ``b`` name the same file: equal once resolved (relative or absolute, through symlinks,
    whether or not the file exists) or, both existing, the same inode (a hard link)."""
    try:
        if Path(a).resolve() == Path(b).resolve():
            return True
    except (OSError, RuntimeError):  # a symlink loop: compare the spellings (the loop is refused elsewhere)
        if os.path.abspath(a) == os.path.abspath(b):
            return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return False


def check_export(out: str | os.PathLike | None, store: Path | None, *, name: str = "out",
                 store_name: str = "store") -> None:
    """Refuse an export ``out`` that is the store ``store`` (or its ``-wal`` / ``-shm`` file) by any spelling, or
    that is named like a store (``.sqlite``): an export is a CSV or Parquet file beside the store.

    Raises
    ------
    ParameterError
        Naming both options and the file.
    """
    if out is None:
        return

    def shown(opt: str, v: Any) -> str:  # --out a.csv on the command line, out='a.csv' in Python
        return f"{opt} {v}" if opt.startswith("--") else f"{opt}={str(v)!r}"

    if Path(out).suffix == ".sqlite":
        raise ParameterError(
            f"{shown(name, out)} is named like a sweep store (.sqlite), but {name} is the export of the runs "
            f"(CSV, or Parquet for .parquet); give {name} a .csv name (the store goes beside it, or where "
            f"{store_name} says)")
    if store is None:
        return
    for s in (store, Path(f"{store}-wal"), Path(f"{store}-shm")):
        if same_path(out, s):
            raise ParameterError(
                f"{shown(name, out)} and {shown(store_name, store)} are the same file ({os.path.realpath(s)}): the "
                f"export would overwrite the store; give {name} another name")


def spec_diff(stored: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """The fields in which two specifications differ, each as ``name (stored X, now Y)``."""
    out = []
    for k in list(dict.fromkeys([*stored, *new])):
        a, b = stored.get(k, "<absent>"), new.get(k, "<absent>")
        if a != b:
            sa, sb = json.dumps(a, default=str), json.dumps(b, default=str)
            if len(sa) > 60 or len(sb) > 60:
                out.append(k)
            else:
                out.append(f"{k} (stored {sa}, now {sb})")
    return out


def _sqlite_problem(path: Path | None, exc: sqlite3.Error) -> str:
    """One line naming the store and what SQLite's error means for it."""
    msg = " ".join(str(exc).split()) or type(exc).__name__
    low = msg.lower()
    if "readonly" in low or "read-only" in low:
        why = "cannot be written (read-only: the file or its folder is not writable)"
    elif "full" in low:
        why = "cannot be written: the disk is full"
    elif "locked" in low or "busy" in low:
        why = f"is locked by another process (waited {BUSY_S:g} s); try again when it is done"
    elif "not a database" in low or "malformed" in low or "corrupt" in low:
        why = "is damaged (not an SQLite database, or a corrupt one); move it away or pass force=True (--force)"
    elif "no such table" in low or "no such column" in low:
        why = "lacks part of the store schema (a damaged or hand-edited store); pass force=True (--force)"
    elif "i/o" in low:
        why = "cannot be read or written (disk I/O error)"
    else:
        why = "failed"
    return f"sweep store {path or '(in memory)'} {why} (sqlite3: {msg})"


@contextlib.contextmanager
def _guard(path: Path | None) -> Iterator[None]:
    """The one place where SQLite's and the file system's errors, and damaged contents, become one-line errors
    naming the store: :class:`StoreError` (OutputError for an OS error)."""
    try:
        yield
    except HysfuzzError:
        raise
    except sqlite3.Error as exc:
        raise StoreError(_sqlite_problem(path, exc)) from None
    except OSError as exc:
        raise os_error(exc, path) from None
    except json.JSONDecodeError as exc:  # damaged contents: params that are not JSON
        raise StoreError(f"sweep store {path or '(in memory)'} is damaged ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}); move it away or pass force=True (--force)") from None


_F = TypeVar("_F", bound=Callable[..., Any])


def _guarded(method: _F) -> _F:
    """A :class:`Store` method whose errors go through :func:`_guard`."""
    @functools.wraps(method)
    def wrapper(self: Store, *a: Any, **k: Any) -> Any:
        with _guard(self.path):
            return method(self, *a, **k)
    return wrapper  # type: ignore[return-value]


def _check_file(path: Path) -> None:
    """Refuse a file that is not a sweep store, with what is wrong and what to do."""
    what = "use another output or pass force=True (--force) to replace it"
    size = path.stat().st_size
    if size == 0:
        raise StoreError(f"{path} is empty (0 bytes), not a sweep store; {what}")
    with open(path, "rb") as fh:
        head = fh.read(len(_SQLITE_MAGIC))
    if head != _SQLITE_MAGIC:
        kind = "a text file (a CSV?)" if all(32 <= b < 127 or b in (9, 10, 13) for b in head) else "not SQLite"
        raise StoreError(f"{path} is {kind}, not a sweep store (SQLite); {what}")


def _create(path: Path, spec_id: str, spec: Mapping[str, Any], columns: Sequence[str],
            plan_json: Sequence[str], version: str) -> None:
    """Write a complete new store next to ``path`` and link it into place (atomic create-if-absent)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        con = sqlite3.connect(tmp)
        try:
            con.execute("PRAGMA journal_mode=WAL")
            _initialise(con, spec_id, spec, columns, plan_json, version)
        finally:
            con.close()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the store the permissions open() would
        try:
            os.link(tmp, path)  # fails if another writer created the store first: then we open theirs
        except FileExistsError:
            pass
        except OSError:  # no hard links on this file system
            if not path.exists():
                os.replace(tmp, path)
    finally:
        for p in (tmp, tmp + "-wal", tmp + "-shm"):
            try:
                os.unlink(p)
            except FileNotFoundError:
                pass


def _initialise(con: sqlite3.Connection, spec_id: str, spec: Mapping[str, Any], columns: Sequence[str],
                plan_json: Sequence[str], version: str) -> None:
    """Create the schema and write the sweep's specification and its planned runs, in one transaction."""
    con.executescript(_DDL)
    with con:
        con.executemany("INSERT INTO meta VALUES (?, ?)", [
            ("schema", SCHEMA), ("version", str(SCHEMA_VERSION)), ("created_by", version)])
        con.execute("INSERT INTO sweep VALUES (?, ?, ?, ?, ?)",
                    (spec_id, json.dumps(spec, sort_keys=True), json.dumps(list(columns)), len(plan_json),
                     time.time()))
        con.executemany("INSERT INTO runs (sweep_id, run, params) VALUES (?, ?, ?)",
                        ((spec_id, i, p) for i, p in enumerate(plan_json)))


class Store:
    """A sweep's SQLite store, opened by one writer (one per process or thread).

    Use :meth:`open`; see the module docstring for the schema and the rules.
    """

    def __init__(self, con: sqlite3.Connection, path: Path | None, sweep_id: str, columns: list[str],
                 plan_json: Sequence[str]) -> None:
        self.con, self.path, self.sweep_id, self.columns = con, path, sweep_id, columns
        self.plan_json = list(plan_json)
        self.owner = f"{_HOST}:{os.getpid()}:{uuid.uuid4().hex[:12]}"
        self.con.isolation_level = None  # explicit transactions only (BEGIN IMMEDIATE)
        with _guard(path):
            self.verify()
            with self._tx():
                self.con.execute("INSERT OR REPLACE INTO owners VALUES (?, ?, ?, ?)",
                                 (self.owner, _HOST, os.getpid(), time.time()))
        _ACTIVE.add(self.owner)

    # -- opening --------------------------------------------------------------------------------------------
    @classmethod
    def open(cls, path: Path | None, spec_id: str, spec: Mapping[str, Any], columns: Sequence[str],
             plan_json: Sequence[str], *, version: str, resume: bool = True, force: bool = False) -> Store:
        """Open (or create) the store of the sweep ``spec_id`` at ``path`` (None: in memory).

        Raises
        ------
        OutputExistsError
            The store exists, ``resume`` is False and not ``force``.
        ParameterError
            The store holds a sweep of another specification (the message names the differing fields).
        StoreError
            The file is not a sweep store (empty, not SQLite, a foreign database, another schema, damaged).
        """
        if path is None:
            con = sqlite3.connect(":memory:", check_same_thread=False)
            _initialise(con, spec_id, spec, columns, plan_json, version)
            return cls(con, None, spec_id, list(columns), plan_json)
        path = Path(path)
        with _guard(path):
            return cls._open(path, spec_id, spec, columns, plan_json, version=version, resume=resume, force=force)

    @classmethod
    def _open(cls, path: Path, spec_id: str, spec: Mapping[str, Any], columns: Sequence[str],
              plan_json: Sequence[str], *, version: str, resume: bool, force: bool) -> Store:
        if path.exists() and (force or not resume):
            if not force:
                raise OutputExistsError(f"{path} exists; pass resume=True to continue it or force=True to overwrite")
            for p in (path, Path(f"{path}-wal"), Path(f"{path}-shm")):
                p.unlink(missing_ok=True)
        if not path.exists():
            _create(path, spec_id, spec, columns, plan_json, version)
        _check_file(path)
        con = sqlite3.connect(path, timeout=BUSY_S, check_same_thread=False)
        try:
            con.execute(f"PRAGMA busy_timeout = {int(BUSY_S * 1000)}")
            st = cls._check_schema(con, path)
            if st is not None:
                con.close()
                raise StoreError(st)
            row = con.execute("SELECT sweep_id, spec FROM sweep").fetchall()
            con.execute("PRAGMA quick_check").fetchall()
        except sqlite3.DatabaseError as exc:
            con.close()
            if isinstance(exc, sqlite3.OperationalError) and "malformed" not in str(exc):
                raise  # read-only, locked, full, I/O: _guard says which
            raise StoreError(f"{path} is damaged ({exc}); move it away or pass force=True (--force) to replace it") \
                from None
        if len(row) != 1:
            con.close()
            raise StoreError(f"{path} holds {len(row)} sweeps (a store holds one); pass force=True to replace it")
        if row[0][0] != spec_id:
            stored = json.loads(row[0][1])
            diff = spec_diff(stored, spec) or ["the specification hash"]
            con.close()
            raise ParameterError(
                f"{path} holds another sweep (differs in: {'; '.join(diff)}); "
                "use another output, or force=True (--force) to start afresh"
            )
        try:
            con.execute("PRAGMA journal_mode=WAL")
            return cls(con, path, spec_id, list(columns), plan_json)
        except BaseException:
            con.close()
            raise

    @staticmethod
    def _check_schema(con: sqlite3.Connection, path: Path) -> str | None:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "meta" not in tables:
            return (f"{path} is an SQLite database but not a hysfuzz sweep store (no table meta; tables: "
                    f"{sorted(tables) or 'none'}); use another output or force=True to replace it")
        meta = dict(con.execute("SELECT key, value FROM meta").fetchall())
        if meta.get("schema") != SCHEMA:
            return f"{path} is not a hysfuzz sweep store (meta schema {meta.get('schema')!r}); use another output"
        if meta.get("version") != str(SCHEMA_VERSION):
            return (f"{path} has store schema version {meta.get('version')}, this hysfuzz reads version "
                    f"{SCHEMA_VERSION}; export it with the hysfuzz that wrote it ({meta.get('created_by')}) or "
                    "pass force=True to replace it")
        for table, need in (("sweep", ("sweep_id", "spec", "columns", "n_runs", "created")), ("runs", _RUNS_COLS),
                            ("owners", ("owner", "host", "pid", "heartbeat"))):
            have = {r[1] for r in con.execute(f"PRAGMA table_info({table})")}
            missing = [c for c in need if c not in have]
            if missing:
                return (f"{path}: table {table} lacks the column(s) {missing} of store schema {SCHEMA_VERSION} "
                        "(a damaged or hand-edited store); pass force=True to replace it")
        return None

    # -- integrity ------------------------------------------------------------------------------------------
    def verify(self) -> None:
        """Refuse a store whose runs are not exactly its specification's (:attr:`plan_json`): run numbers 0..n-1
        each once with the planned parameters, a done run with a status, nothing of another sweep.

        Raises
        ------
        StoreError
            Naming the file and the first mismatch.
        """
        with _guard(self.path):
            bad = self._first_mismatch()
        if bad is not None:
            raise StoreError(
                f"sweep store {self.path or '(in memory)'} does not match its specification ({bad}): it was "
                "edited or damaged; move it away, or pass force=True (--force) to start afresh")

    def _first_mismatch(self) -> str | None:
        plan, n = self.plan_json, len(self.plan_json)
        (n_runs,) = self.con.execute("SELECT n_runs FROM sweep WHERE sweep_id = ?", (self.sweep_id,)).fetchone()
        if n_runs != n:
            return f"it records {n_runs} runs, the specification has {n}"
        other = self.con.execute("SELECT run FROM runs WHERE sweep_id != ? ORDER BY run LIMIT 1",
                                 (self.sweep_id,)).fetchone()
        if other is not None:
            return f"run {other[0]} belongs to another sweep"
        expect = 0
        for run, params in self.con.execute("SELECT run, params FROM runs WHERE sweep_id = ? ORDER BY run",
                                            (self.sweep_id,)):
            if not isinstance(run, int) or run < 0 or run >= n:
                return f"run {run!r} is not one of the specification's runs 0..{n - 1}"
            if run != expect:
                return f"run {expect} is missing"
            if params != plan[run]:
                try:
                    same = json.loads(params) == json.loads(plan[run])
                except (TypeError, ValueError):
                    return f"run {run} has parameters {str(params)[:60]!r}, which are not JSON"
                if not same:
                    return f"run {run} has parameters {str(params)[:60]}, the specification {plan[run][:60]}"
            expect += 1
        if expect < n:
            return f"run {expect} is missing"
        bad = self.con.execute("SELECT run, status FROM runs WHERE sweep_id = ? AND state = 'done' AND "
                               "(status IS NULL OR status NOT IN ('ok', 'failed')) ORDER BY run LIMIT 1",
                               (self.sweep_id,)).fetchone()
        if bad is not None:
            return f"run {bad[0]} is done with status {bad[1]!r}"
        return None

    # -- claims and results ---------------------------------------------------------------------------------
    @_guarded
    def claimants(self) -> list[tuple[str, int, float, int]]:
        """The other writers holding claims, live or not: (host, pid, last write, runs claimed), by host and pid."""
        return [(h, int(p), float(hb), int(n)) for h, p, hb, n in self.con.execute(
            "SELECT o.host, o.pid, o.heartbeat, count(*) FROM runs r JOIN owners o ON r.owner = o.owner "
            "WHERE r.sweep_id = ? AND r.state = 'claimed' AND r.owner != ? GROUP BY o.owner ORDER BY o.host, o.pid",
            (self.sweep_id, self.owner))]

    def _alive(self, owner: str, host: str, pid: int, heartbeat: float, now: float) -> bool:
        if owner == self.owner:
            return True
        if host == _HOST:
            if pid == os.getpid():
                return owner in _ACTIVE
            return pid_alive(pid)
        return now - heartbeat < LEASE_S

    @_guarded
    def reclaim_stale(self) -> int:
        """Put runs claimed by writers that are gone back to ``todo``; returns how many."""
        now = time.time()
        with self._tx():
            owners = self.con.execute("SELECT owner, host, pid, heartbeat FROM owners").fetchall()
            dead = [o for o, h, p, hb in owners if not self._alive(o, h, p, hb, now)]
            claimed = {r[0] for r in self.con.execute(
                "SELECT DISTINCT owner FROM runs WHERE sweep_id = ? AND state = 'claimed'", (self.sweep_id,))}
            dead += [o for o in claimed if o not in {x[0] for x in owners}]
            n = 0
            for o in dead:
                n += self.con.execute("UPDATE runs SET state = 'todo', owner = NULL, claimed_at = NULL "
                                      "WHERE sweep_id = ? AND state = 'claimed' AND owner = ?",
                                      (self.sweep_id, o)).rowcount
                self.con.execute("DELETE FROM owners WHERE owner = ?", (o,))
        return n

    def _tx(self) -> _Immediate:
        return _Immediate(self.con)

    @_guarded
    def claim(self, n: int) -> list[int]:
        """Claim up to ``n`` runs still to do (lowest run numbers first)."""
        now = time.time()
        with self._tx():
            runs = [r[0] for r in self.con.execute(
                "SELECT run FROM runs WHERE sweep_id = ? AND state = 'todo' ORDER BY run LIMIT ?",
                (self.sweep_id, int(n)))]
            if runs:
                self.con.executemany(
                    "UPDATE runs SET state = 'claimed', owner = ?, claimed_at = ? "
                    "WHERE sweep_id = ? AND run = ? AND state = 'todo'",
                    ((self.owner, now, self.sweep_id, r) for r in runs))
            self.con.execute("UPDATE owners SET heartbeat = ? WHERE owner = ?", (now, self.owner))
        return runs

    @_guarded
    def finish(self, rows: Iterable[Mapping[str, Any]]) -> int:
        """Write finished runs (rows with ``run`` and the result columns); a run already done is kept as is."""
        now = time.time()
        n = 0
        with self._tx():
            for row in rows:
                vals = [row.get(k) for k in _RESULT_COLS]
                n += self.con.execute(
                    f"UPDATE runs SET state = 'done', owner = ?, finished_at = ?, "
                    f"{', '.join(f'{k} = ?' for k in _RESULT_COLS)} "
                    "WHERE sweep_id = ? AND run = ? AND state != 'done'",
                    (self.owner, now, *vals, self.sweep_id, int(row["run"]))).rowcount
            self.con.execute("UPDATE owners SET heartbeat = ? WHERE owner = ?", (now, self.owner))
        return n

    @_guarded
    def release(self) -> int:
        """Put this writer's unfinished claims back to ``todo`` (an interrupted or failed writer)."""
        with self._tx():
            return self.con.execute("UPDATE runs SET state = 'todo', owner = NULL, claimed_at = NULL "
                                    "WHERE sweep_id = ? AND state = 'claimed' AND owner = ?",
                                    (self.sweep_id, self.owner)).rowcount

    @_guarded
    def counts(self) -> dict[str, int]:
        """How many runs are ``todo``, ``claimed`` and ``done``."""
        out = {"todo": 0, "claimed": 0, "done": 0}
        for s, n in self.con.execute("SELECT state, count(*) FROM runs WHERE sweep_id = ? GROUP BY state",
                                     (self.sweep_id,)):
            out[s] = n
        return out

    @_guarded
    def done_runs(self) -> set[int]:
        """The run numbers already done."""
        return {r[0] for r in self.con.execute("SELECT run FROM runs WHERE sweep_id = ? AND state = 'done'",
                                               (self.sweep_id,))}

    @_guarded
    def rows(self) -> list[dict[str, Any]]:
        """Every finished run as a row: ``run``, its parameters, the result columns (by run)."""
        out = []
        for rec in self.con.execute(
                f"SELECT run, params, {', '.join(_RESULT_COLS)} FROM runs WHERE sweep_id = ? AND state = 'done' "
                "ORDER BY run", (self.sweep_id,)):
            row = {"run": rec[0], **json.loads(rec[1])}
            row.update(dict(zip(_RESULT_COLS, rec[2:], strict=True)))
            out.append(row)
        return out

    def close(self) -> None:
        """Release this writer's claims and close the connection."""
        try:
            self.release()
            with self._tx():
                self.con.execute("DELETE FROM owners WHERE owner = ?", (self.owner,))
        except sqlite3.Error:
            pass
        finally:
            _ACTIVE.discard(self.owner)
            self.con.close()


class _Immediate:
    """``with`` block of one ``BEGIN IMMEDIATE`` transaction (the write lock taken at once)."""

    def __init__(self, con: sqlite3.Connection) -> None:
        self.con = con

    def __enter__(self) -> sqlite3.Connection:
        self.con.execute("BEGIN IMMEDIATE")
        return self.con

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        if exc_type is None:
            self.con.execute("COMMIT")
        else:
            try:
                self.con.execute("ROLLBACK")
            except sqlite3.Error:  # the transaction is gone already (a full disk, an I/O error): keep its error
                pass
