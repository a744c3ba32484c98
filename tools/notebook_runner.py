"""Execute the notebooks of ``notebooks/`` once, for the docs build and the tests alike (#17).

The notebooks are stored without outputs. :func:`execute` runs one top to bottom with nbclient in a fresh
``python3`` kernel (ipykernel), in an empty temporary working directory (a notebook must not write files
there), with this source tree first on the kernel's path, and writes the executed copy to a given folder.
The mkdocs hook (tools/mkdocs_hooks.py) renders those copies, so the site shows every output and figure;
tests/conftest.py runs them once per test session and hands the folder to the docs build, so the default
test run executes each notebook once.

Repeated builds reuse executed copies (#28, :func:`execute_cached`): an executed notebook is stored under a
cache folder by a key, the sha256 of everything its outputs depend on (:func:`cache_key`): the notebook file,
every file of the ``hysfuzz`` package and of this runner, the Python version, every installed distribution's
name and version, and the C compiler (notebooks 05 and 09 compile C). A run is stored only when it succeeded,
and a hit copies the stored notebook; a changed notebook, package source, dependency or compiler is a miss.
The folder is ``HYSFUZZ_NOTEBOOK_CACHE`` (``off`` runs every notebook), by default ``.cache/notebooks/`` of
the source tree (ignored by git, so a fresh clone, as in CI, starts cold and executes every notebook).
"""

from __future__ import annotations

import hashlib
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

PACKAGE = ROOT / "hysfuzz"
DEFAULT_CACHE = ROOT / ".cache" / "notebooks"
#: files of the package that are not its sources (bytecode, CasADi's jit temporaries): not in the key
NOT_SOURCE = ("*.pyc", "jit_tmp*", "hysfuzz_jit*", "tmp_casadi_compiler_shell*")

#: seconds allowed for one cell, and for a whole notebook
CELL_TIMEOUT = 300
NOTEBOOK_TIMEOUT = 600


@dataclass
class Run:
    """What executing one notebook gave: the executed copy, the error (a traceback) and the files it left."""

    source: Path
    executed: Path
    error: str | None
    left_files: list[str]
    seconds: float
    cached: bool = False

    @property
    def ok(self) -> bool:
        return self.error is None and not self.left_files


@contextmanager
def _time_limit(seconds: int, what: str):
    """Fail with TimeoutError when the block runs longer than ``seconds`` (POSIX main thread only)."""
    if not hasattr(signal, "SIGALRM") or threading.current_thread() is not threading.main_thread():
        yield
        return

    def _alarm(signum, frame):
        raise TimeoutError(f"{what} took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@contextmanager
def _environment(**values: str):
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def inject_parameters(nb: Any, parameters: dict[str, Any]) -> None:
    """Papermill's convention: a code cell ``name = value`` (``repr``) after the cell tagged ``parameters``.

    Raises ValueError when the notebook has no such cell, or when a name is not assigned in it (a typo would
    otherwise run the notebook unchanged).
    """
    import nbformat

    cells = [i for i, c in enumerate(nb.cells) if "parameters" in c.get("metadata", {}).get("tags", [])]
    if not cells:
        raise ValueError("the notebook has no cell tagged 'parameters'")
    i = cells[0]
    src = nb.cells[i].source
    for name in parameters:
        if not re.search(rf"^{re.escape(name)}\s*=", src, flags=re.M):
            raise ValueError(f"{name!r} is not a parameter of the notebook (its parameters cell: {src!r})")
    cell = nbformat.v4.new_code_cell("\n".join(f"{k} = {v!r}" for k, v in parameters.items()))
    cell.metadata["tags"] = ["injected-parameters"]
    nb.cells.insert(i + 1, cell)


def execute(path: Path, out_dir: Path, parameters: dict[str, Any] | None = None) -> Run:
    """Execute the notebook ``path`` and write the executed copy (outputs and all) to ``out_dir/path.name``.

    ``parameters``: values that replace those of the notebook's cell tagged ``parameters``
    (:func:`inject_parameters`), e.g. a wrong input that the notebook's assertions must catch.
    """
    import nbclient
    import nbformat

    out_dir.mkdir(parents=True, exist_ok=True)
    nb = nbformat.read(path, as_version=4)
    if parameters:
        inject_parameters(nb, parameters)
    error = None
    start = time.perf_counter()
    path_env = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    with tempfile.TemporaryDirectory(prefix=f"{path.stem}-") as work, \
            _environment(PYTHONPATH=path_env, MPLBACKEND="module://matplotlib_inline.backend_inline"):
        client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                                         resources={"metadata": {"path": work}})
        try:
            with _time_limit(NOTEBOOK_TIMEOUT, path.name):
                client.execute()
        except Exception:  # noqa: BLE001 - a failing cell is reported by the caller (a test, the docs build)
            error = traceback.format_exc()
        left = sorted(p.name for p in Path(work).iterdir())
    errors = [out for cell in nb.cells if cell.cell_type == "code" for out in cell.get("outputs", [])
              if out.output_type == "error"]
    if errors and error is None:
        error = "\n".join("\n".join(out.get("traceback", [])) for out in errors)
    executed = out_dir / path.name
    nbformat.write(nb, executed)
    return Run(path, executed, error, left, time.perf_counter() - start)


def _environment_key() -> bytes:
    """What every notebook's outputs depend on besides its own file: the package, the runner, the environment."""
    from importlib import metadata

    h = hashlib.sha256()
    files = sorted(p for p in PACKAGE.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                   and not any(p.match(pattern) for pattern in NOT_SOURCE))
    for path in files:
        h.update(path.relative_to(PACKAGE).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(b"runner\0" + Path(__file__).read_bytes())
    h.update(f"{sys.version}|{platform.platform()}".encode())
    for name, version in sorted({(d.metadata["Name"] or "", d.version) for d in metadata.distributions()}):
        h.update(f"{name}=={version}\n".encode())
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc") or ""
    if cc:
        try:
            version = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
        except (OSError, subprocess.SubprocessError) as exc:
            version = f"unavailable: {exc}"
        h.update(f"{cc}|{version}".encode())
    return h.digest()


def cache_key(path: Path, environment: bytes | None = None) -> str:
    """The sha256 (hex) of the notebook ``path`` and of everything else its outputs depend on (module doc)."""
    h = hashlib.sha256(_environment_key() if environment is None else environment)
    h.update(Path(path).read_bytes())
    return h.hexdigest()


def cache_folder() -> Path | None:
    """The cache folder (``HYSFUZZ_NOTEBOOK_CACHE``, default ``.cache/notebooks/``), None when ``off``."""
    given = os.environ.get("HYSFUZZ_NOTEBOOK_CACHE")
    if given is not None and given.strip().lower() in ("off", "0", ""):
        return None
    return Path(given) if given else DEFAULT_CACHE


def execute_cached(path: Path, out_dir: Path, cache: Path | None, environment: bytes | None = None) -> Run:
    """:func:`execute`, or the executed copy stored under ``cache`` by :func:`cache_key` (None: no cache)."""
    if cache is None:
        return execute(path, out_dir)
    stored = cache / cache_key(path, environment) / path.name
    if stored.is_file():
        out_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(stored, out_dir / path.name)
        return Run(path, out_dir / path.name, None, [], 0.0, cached=True)
    run = execute(path, out_dir)
    if run.ok:
        from hysfuzz._io import atomic_write

        data = run.executed.read_bytes()
        atomic_write(stored, lambda fh: fh.write(data))
    return run


def execute_all(out_dir: Path, notebooks: list[Path] | None = None, *, cache: Path | None = None) -> dict[str, Run]:
    """Execute every notebook (in order) into ``out_dir``: ``{file name: Run}``, reusing ``cache`` if given."""
    environment = _environment_key() if cache is not None else None
    return {p.name: execute_cached(p, out_dir, cache, environment)
            for p in (NOTEBOOKS if notebooks is None else notebooks)}
