"""Checks every verb and every writing API call makes before the first simulation: targets, sizes, locks.

What is checked (see docs/failure-modes.md, "Outputs and sizes")
---------------------------------------------------------------
* **Targets** (:func:`check_file`, :func:`check_folder`): the path is not a dangling symlink or a symlink
  loop; a file does not go where a folder is, nor a folder where a file is; the nearest existing parent is a
  folder we may write into (the missing folders below it are made when writing); a plot's extension is one
  matplotlib writes (:func:`hysfuzz.plots.plot_formats`); an existing target is refused unless ``force``.
* **Sizes** (:func:`check_samples`, :func:`check_runs`): the samples of one run (``T/dt + 1``), the bytes
  of its result (samples x signals x 8) and the number of runs of a sweep are bounded by :data:`MAX_SAMPLES`,
  :data:`MAX_RESULT_BYTES` and :data:`MAX_RUNS`; above them a :class:`~hysfuzz.errors.ParameterError` names
  the parameter and the limit, instead of a MemoryError after minutes of work.
* **Folders of files** (:func:`staged_folder`): a verb that writes a folder builds it in a hidden staging
  folder beside the target, under a lock file, and renames it into place only when every file is written; a
  second writer is refused (:class:`~hysfuzz.errors.OutputLockedError`) and an interrupted run leaves the old
  folder as it was.
* **Leftovers**: hidden temporary files and staging folders carry the writer's pid in their names
  (``.hysfuzz-tmp-<pid>-...``, ``.hysfuzz-stage-<pid>-...``); those of a dead process (e.g. killed by
  SIGKILL) are removed by the next check of the same folder (:func:`clean_stale`).

OS errors that still happen while writing are turned into one :class:`~hysfuzz.errors.OutputError` naming
the path and the errno's meaning (:func:`os_error`).
"""

from __future__ import annotations

import errno
import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import OutputError, OutputExistsError, OutputLockedError, ParameterError

__all__ = [
    "MAX_SAMPLES", "MAX_RESULT_BYTES", "MAX_RUNS", "TMP_PREFIX", "STAGE_PREFIX",
    "check_samples", "check_runs", "check_file", "check_folder", "os_error",
    "clean_stale", "staged_folder", "Stage",
]

#: most samples (T/dt + 1) of one simulation
MAX_SAMPLES = 100_000_000
#: most bytes of one simulation's result (samples x signals x 8 bytes)
MAX_RESULT_BYTES = 4 * 1024**3
#: most runs of one sweep
MAX_RUNS = 10_000_000
#: name prefix of the hidden temporary files of atomic writes (followed by the writer's pid)
TMP_PREFIX = ".hysfuzz-tmp-"
#: name prefix of the hidden staging folders (followed by the writer's pid)
STAGE_PREFIX = ".hysfuzz-stage-"
_OLD_PREFIX = ".hysfuzz-old-"
_LOCK_SUFFIX = ".hysfuzz-lock"
_PID_NAME = re.compile(r"^\.hysfuzz-(?:tmp|stage|old)-(\d+)-")


# ------------------------------------------------------------------------------------------------ sizes
def check_samples(T: float, dt: float, signals: int = 1, *, runs: int = 1) -> int:
    """The samples of one run, ``round(T/dt) + 1``; ParameterError above the limits (:data:`MAX_SAMPLES`, bytes).

    Parameters
    ----------
    T, dt : float
        Horizon and sample time / output grid step (s), already checked positive.
    signals : int
        Columns stored per sample (states, input, diagnostics, ...).
    runs : int
        Results held at once (only for the message).
    """
    ratio = T / dt
    if not ratio < MAX_SAMPLES:  # also catches inf
        raise ParameterError(
            f"T/dt must give at most {MAX_SAMPLES:.3g} samples per run (got T={T:g}, dt={dt:g}: "
            f"{ratio:.3g} samples); shorten T or enlarge dt"
        )
    n = int(round(ratio)) + 1
    size = n * max(1, int(signals)) * 8
    if size > MAX_RESULT_BYTES:
        raise ParameterError(
            f"T/dt gives a result of about {size / 1024**3:.3g} GiB ({n} samples x {signals} signals x 8 bytes), "
            f"above the limit of {MAX_RESULT_BYTES / 1024**3:.3g} GiB per run (got T={T:g}, dt={dt:g}); "
            f"shorten T or enlarge dt"
        )
    return n


def check_runs(runs: int, name: str = "runs") -> int:
    """``runs`` as an int in 1..:data:`MAX_RUNS` (ParameterError naming ``name`` otherwise)."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ParameterError(f"{name} must be a positive integer (got {runs!r})")
    if runs > MAX_RUNS:
        raise ParameterError(f"{name} must be at most {MAX_RUNS:.3g} (got {runs}); split the sweep")
    return runs


# ------------------------------------------------------------------------------------------------ targets
def os_error(exc: OSError, path: str | os.PathLike | None = None, action: str = "write") -> OutputError:
    """One :class:`OutputError` line for an OS error: the path and the errno's meaning (strerror)."""
    where = exc.filename if exc.filename is not None else path
    why = exc.strerror or (os.strerror(exc.errno) if exc.errno else str(exc))
    return OutputError(f"cannot {action} {where}: {why}")


def _pre(name: str | None) -> str:
    return f"{name}: " if name else ""


def _stat_problem(p: Path) -> str | None:
    """Why ``p`` cannot be used (dangling symlink, loop, unreadable), or None if it is missing or fine."""
    try:
        os.stat(p)
    except FileNotFoundError:
        if os.path.islink(p):
            return f"{p} is a dangling symlink (to {os.readlink(p)}); remove it or point it at a folder"
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return f"{p} is a symlink loop; remove the link"
        if exc.errno == errno.ENOTDIR:
            return None  # reported by the parent walk as a file where a folder goes
        return f"cannot use {p}: {exc.strerror}"
    return None


def _check_parent(path: Path, name: str | None) -> None:
    """The nearest existing parent of ``path`` is a writable folder; no parent is a file, link loop or dangling."""
    parent = path.parent
    chain = [parent, *parent.parents]
    for p in reversed(chain):  # from the root down: the first problem met is the one to fix
        why = _stat_problem(p)
        if why:
            raise OutputError(f"{_pre(name)}{why}")
        if not p.exists():
            break
        if not p.is_dir():
            raise OutputError(f"{_pre(name)}{p} is a file, so {path} cannot be made under it")
    existing = next((p for p in chain if p.exists()), Path("."))
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{_pre(name)}cannot write into {existing}: {os.strerror(errno.EACCES)}")


def check_file(path: str | os.PathLike, *, name: str | None = "out", force: bool = False,
               formats: set[str] | None = None) -> Path:
    """Check a file target before any work; return it as a Path.

    Parameters
    ----------
    path : path-like
        The file to write.
    name : str
        The parameter (or CLI option) it came from, for the messages.
    force : bool
        An existing file may be overwritten.
    formats : set of str, optional
        Allowed extensions without the dot (e.g. :func:`hysfuzz.plots.plot_formats`).
    """
    path = Path(path)
    if formats is not None:
        ext = path.suffix.lstrip(".").lower()
        if ext not in formats:
            raise ParameterError(
                f"{name} must end in one of .{', .'.join(sorted(formats))} (got {str(path)!r})"
            )
    why = _stat_problem(path)
    if why:
        raise OutputError(f"{_pre(name)}{why}")
    if path.is_dir():
        raise OutputError(f"{_pre(name)}{path} is a folder where a file goes; give a file name")
    _check_parent(path, name)
    clean_stale(path.parent)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; pass force=True to overwrite it")
    return path


def check_folder(path: str | os.PathLike, *, name: str = "out") -> Path:
    """Check a folder target before any work (existing files in it are the caller's business)."""
    path = Path(path)
    why = _stat_problem(path)
    if why:
        raise OutputError(f"{_pre(name)}{why}")
    if path.exists() and not path.is_dir():
        raise OutputError(f"{_pre(name)}{path} is a file where a folder goes")
    _check_parent(path, name)
    if path.exists() and not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"{_pre(name)}cannot write into {path}: {os.strerror(errno.EACCES)}")
    clean_stale(path.parent)
    if path.is_dir():
        clean_stale(path)
    return path


# ------------------------------------------------------------------------------------------------ leftovers
def pid_alive(pid: int) -> bool:
    """Whether the process ``pid`` of this host can still write: it exists and is not a zombie (``/proc``)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OverflowError:
        return False
    try:  # a zombie is dead for our purpose
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def clean_stale(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files, staging folders and stale locks in ``folder`` left by dead processes.

    An old folder moved aside by an interrupted replace (``.hysfuzz-old-<pid>-<name>``) is moved back when
    ``<name>`` is missing, else removed. Returns what was removed or restored.
    """
    folder = Path(folder)
    done: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return done
    for ent in entries:
        p = Path(ent.path)
        if ent.name.endswith(_LOCK_SUFFIX) and ent.name.startswith("."):
            pid = _lock_pid(p)
            if pid is not None and not pid_alive(pid):
                p.unlink(missing_ok=True)
                done.append(p)
            continue
        m = _PID_NAME.match(ent.name)
        if not m or pid_alive(int(m.group(1))):
            continue
        try:
            if ent.name.startswith(_OLD_PREFIX):
                final = folder / ent.name[m.end():]
                if not final.exists():
                    os.replace(p, final)
                    done.append(final)
                    continue
            if ent.is_dir(follow_symlinks=False):
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            done.append(p)
        except OSError:
            pass
    return done


# ------------------------------------------------------------------------------------------------ locks, staging
def lock_path(target: str | os.PathLike) -> Path:
    """The lock file of ``target``: ``.<name>.hysfuzz-lock`` beside it."""
    target = Path(target)
    return target.parent / f".{target.name}{_LOCK_SUFFIX}"


def _lock_pid(p: Path) -> int | None:
    try:
        return int(p.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _acquire(target: Path, name: str) -> Path:
    lock = lock_path(target)
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            pid = _lock_pid(lock)
            if pid is not None and not pid_alive(pid):
                lock.unlink(missing_ok=True)  # a writer that died: take over
                continue
            who = f"process {pid}" if pid is not None else "another process"
            raise OutputLockedError(
                f"{_pre(name)}{target} is being written by {who} (lock {lock}); wait for it to finish, or remove "
                f"the lock if no such run is going"
            ) from None
        except OSError as exc:
            raise os_error(exc, lock) from None
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
        return lock
    raise OutputLockedError(f"{_pre(name)}could not take the lock {lock}")


class Stage:
    """A staging folder for ``target``; :meth:`path` maps a final path to where it is written meanwhile."""

    def __init__(self, target: Path, stage: Path) -> None:
        self.target = target
        self.folder = stage

    def path(self, final: str | os.PathLike) -> Path:
        """Where the file that ends up at ``final`` (inside the target) is written while staging."""
        return self.folder / Path(final).relative_to(self.target)


@contextmanager
def staged_folder(target: str | os.PathLike, *, name: str = "out", force: bool = False,
                  replace: bool = True) -> Iterator[Stage]:
    """Build the folder ``target`` in a hidden staging folder beside it; move it into place only when complete.

    On entry: the target is checked (:func:`check_folder`), a lock file beside it is taken
    (:class:`~hysfuzz.errors.OutputLockedError` if another live process holds it) and the staging folder is
    made. On a clean exit the staged files go into place; on any exception the staging folder is removed and
    the target is left as it was.

    Parameters
    ----------
    target : path-like
        The folder to write.
    name : str
        The parameter (or CLI option) for the messages.
    force : bool
        With ``replace``: an existing non-empty target is replaced as a whole.
    replace : bool
        True: the staging folder replaces the target (a non-empty target needs ``force``). False: the staged
        files are moved into the existing target one by one (each complete; other files there stay).
    """
    target = check_folder(target, name=name)
    if target.name in ("", ".", ".."):  # "." or "..": the folder's own name is needed beside it
        target = Path(os.path.abspath(target))
    if replace and target.is_dir() and any(target.iterdir()) and not force:
        raise OutputExistsError(f"{target} exists and is not empty; pass force=True to replace it as a whole")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise os_error(exc, target.parent) from None
    lock = _acquire(target, name)
    stage = target.parent / f"{STAGE_PREFIX}{os.getpid()}-{target.name}"
    try:
        shutil.rmtree(stage, ignore_errors=True)
        try:
            stage.mkdir()
        except OSError as exc:
            raise os_error(exc, stage) from None
        yield Stage(target, stage)
        _commit(stage, target, replace)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        lock.unlink(missing_ok=True)


def _commit(stage: Path, target: Path, replace: bool) -> None:
    umask = os.umask(0)
    os.umask(umask)
    try:
        if not replace and target.is_dir():
            for p in sorted(stage.rglob("*")):
                if p.is_file():
                    dest = target / p.relative_to(stage)
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(p, dest)
            return
        os.chmod(stage, 0o777 & ~umask)
        if target.exists():
            old = target.parent / f"{_OLD_PREFIX}{os.getpid()}-{target.name}"
            os.replace(target, old)  # the old folder stays whole under a hidden name for the instant between
            os.replace(stage, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(stage, target)
    except OSError as exc:
        raise os_error(exc, target) from None
