"""Scenarios by name: the paper's examples, or your own ``FILE.py:FUNCTION`` or ``package.module:FUNCTION``.

Every verb of the command line that takes a scenario (``run``, ``codegen``, ``sweep``, ``study hysteresis
--scenario``, ``design --scenario``) resolves it here, with :func:`load_builder` / :func:`load_scenario`:

* ``example1``, ``example2``, ``example3``: the paper's examples (:mod:`hysfuzz.examples`);
* ``path/to/my_plant.py:build``: the function ``build`` of a Python file (``path/to/my_plant.py`` alone means
  ``:build``); the file is executed as a module of its own, it need not be on ``sys.path``;
* ``mypackage.plants:build``: the function ``build`` of an importable module.

The function returns a :class:`~hysfuzz.Scenario`; its keyword parameters (if any) are what ``--seed`` and a
sweep's ``--param plant.<name>`` / ``--param <name>`` set. An error raised while the file is loaded or the
function runs (a typo, a bad ``Plant(...)`` argument) becomes a :class:`~hysfuzz.errors.UserCodeError` whose
message is one line naming the innermost line *of the user's file* involved,
``my_plant.py:14: ParameterError: n must be a positive integer (got n=0) (while calling build)``;
the original exception is chained (``--debug`` prints its traceback).

While the user's code runs (loading the file or module, and every call of its function) :func:`user_code` holds:

* what it prints on ``sys.stdout`` goes to ``sys.stderr``, so that a verb's ``--json`` output stays one JSON object;
* a ``SystemExit`` (``sys.exit()`` in the file) is a :class:`~hysfuzz.errors.UserCodeError` naming the file and
  line, never a silent exit of the verb; a ``KeyboardInterrupt`` passes through (the CLI exits 130);
* for a file: its folder is first on ``sys.path``, as Python does for a script, so that it can import a module
  beside it (``import my_stage`` for ``my_stage.py``); ``sys.path`` is restored afterwards. An imported sibling
  stays in ``sys.modules`` under its name (as in a script), but a module of the same name imported from
  elsewhere (another scenario file's folder, the working directory) is set aside while the file runs and put
  back afterwards: two files with a ``my_stage.py`` each, in two folders, each get their own.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
import threading
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager, redirect_stdout
from pathlib import Path
from typing import Any

from . import examples as _examples
from .errors import ParameterError, UserCodeError
from .scenario import Scenario

__all__ = ["ScenarioBuilder", "load_builder", "load_scenario", "is_example", "user_code", "SCENARIO_HELP"]

#: the help text of a scenario argument on the command line
SCENARIO_HELP = (
    "example1, example2, example3, or your own scenario: FILE.py:FUNCTION or package.module:FUNCTION "
    "(a function returning a hysfuzz.Scenario)"
)


def is_example(spec: Any) -> bool:
    """True if ``spec`` names one of the paper's examples."""
    return isinstance(spec, str) and spec in _examples.EXAMPLES


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _same_file(a: str | None, b: str | None) -> bool:
    if not a or not b:
        return False
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


def _user_error(exc: BaseException, filename: str | None, shown: str, what: str) -> UserCodeError:
    """One-line UserCodeError at the innermost frame of ``filename`` in ``exc``'s traceback."""
    line: int | None = None
    if isinstance(exc, SyntaxError) and _same_file(exc.filename, filename):
        line = exc.lineno
        text = f"{type(exc).__name__}: {exc.msg}"
    else:
        frames = [f for f in traceback.extract_tb(exc.__traceback__) if _same_file(f.filename, filename)]
        if frames:
            line = frames[-1].lineno
        if isinstance(exc, SystemExit):  # sys.exit() in a scenario: an error of the file, not the verb's exit
            text = f"SystemExit: the code called sys.exit({exc.code!r}); a scenario must return a Scenario or raise"
        else:
            text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    where = f"{shown}:{line}" if line is not None else shown
    err = UserCodeError(_one_line(f"{where}: {text} (while {what})"), filename=filename, lineno=line)
    return err


_KEEP = frozenset(sys.stdlib_module_names) | {"hysfuzz"}  # never set aside: the standard library and us
#: per scenario folder, its own modules that were set aside for a same-named module (put back on its next run)
_OWN: dict[Path, dict[str, Any]] = {}
#: user code runs one call at a time: sys.stdout, sys.path and sys.modules are process-wide, and a sweep builds its
#: runs' scenarios on several threads (re-entrant: a build may load another scenario)
_LOCK = threading.RLock()


def _inside(path: str | None, folder: Path) -> bool:
    if not path:
        return False
    try:
        return Path(path).resolve().is_relative_to(folder)
    except (OSError, ValueError):
        return False


def _module_names(folder: Path) -> set[str]:
    """The top-level modules a script in ``folder`` can import from it: ``NAME.py`` and packages ``NAME/``."""
    try:
        return {p.stem if p.suffix == ".py" else p.name for p in folder.iterdir()
                if (p.suffix == ".py" and p.is_file()) or (p / "__init__.py").is_file()} - _KEEP
    except OSError:
        return set()


@contextmanager
def user_code(folder: str | os.PathLike | None = None) -> Iterator[None]:
    """The frame in which the user's code runs (module docstring): stdout to stderr; ``folder`` first on sys.path.

    ``folder`` (the scenario file's, or None for an importable module): while inside, a module imported earlier
    under the name of a module in ``folder`` (``folder/NAME.py`` or ``folder/NAME/``) but from elsewhere is set
    aside, so that ``import NAME`` gets the sibling (the one this folder imported before, if any); on exit
    ``sys.path`` is restored and the set-aside modules are put back. One thread at a time is inside (a lock).
    """
    with _LOCK:
        yield from _user_code(folder)


def _user_code(folder: str | os.PathLike | None) -> Iterator[None]:
    hidden: dict[str, Any] = {}
    root = None if folder is None else Path(folder).resolve()
    if root is not None:
        names = _module_names(root)
        for name in [n for n in sys.modules if n.partition(".")[0] in names]:
            if not _inside(getattr(sys.modules[name], "__file__", None), root):
                hidden[name] = sys.modules.pop(name)
        sys.modules.update(_OWN.pop(root, {}))
        sys.path.insert(0, str(root))
    try:
        with redirect_stdout(sys.stderr):
            yield
    finally:
        if root is not None:
            try:
                sys.path.remove(str(root))  # the first occurrence: the one put there
            except ValueError:  # the user's code removed it itself
                pass
            own = {n: sys.modules.pop(n) for n in hidden if n in sys.modules}
            if own:
                _OWN[root] = own
        sys.modules.update(hidden)


class ScenarioBuilder:
    """A function that builds a :class:`~hysfuzz.Scenario`, found by :func:`load_builder`.

    Calling it with keyword arguments calls the function (``builder(seed=3)``); an unknown keyword is a
    ParameterError listing the function's parameters, an error inside the user's code a one-line
    :class:`~hysfuzz.errors.UserCodeError`, a result that is not a Scenario a UserCodeError too.

    Attributes
    ----------
    spec : str
        What was asked for (``"example1"``, ``"my_plant.py:build"``).
    name : str
        A label: the example's name or the spec.
    filename : str or None
        The file the function lives in (None for the paper's examples).
    """

    def __init__(self, spec: str, fn: Callable[..., Any], filename: str | None, shown: str,
                 folder: str | None = None) -> None:
        self.spec = spec
        self._folder = folder
        self.name = spec
        self.fn = fn
        self.filename = filename
        self._shown = shown
        try:
            sig = inspect.signature(fn)
        except (TypeError, ValueError):  # a builtin or an odd callable: take what it takes
            sig = None
        self._sig = sig

    @property
    def is_example(self) -> bool:
        """True for the paper's examples."""
        return is_example(self.spec)

    @property
    def parameters(self) -> list[str] | None:
        """The keyword parameters the function takes (None: any, it has ``**kwargs``)."""
        if self._sig is None:
            return None
        ps = list(self._sig.parameters.values())
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in ps):
            return None
        return [p.name for p in ps if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]

    def accepts(self, name: str) -> bool:
        """True if the function takes the keyword ``name``."""
        known = self.parameters
        return known is None or name in known

    def __call__(self, **kwargs: Any) -> Scenario:
        known = self.parameters
        if known is not None:
            unknown = sorted(set(kwargs) - set(known))
            if unknown:
                raise ParameterError(
                    f"{self.spec} has no parameter {', '.join(map(repr, unknown))} (its parameters: {known})"
                )
        if self.is_example:
            return _examples.get(self.spec, **kwargs)
        try:
            with user_code(self._folder):
                sc = self.fn(**kwargs)
        except (Exception, SystemExit) as exc:
            raise _user_error(exc, self.filename, self._shown, f"calling {self._func_label()}") from exc
        if not isinstance(sc, Scenario):
            raise UserCodeError(
                f"{self.spec} must return a hysfuzz.Scenario (got {type(sc).__name__})", filename=self.filename
            )
        return sc

    def _func_label(self) -> str:
        return f"{getattr(self.fn, '__name__', 'the function')}()"

    def sweep_source(self) -> str | Callable[[dict[str, Any]], Scenario]:
        """What :func:`hysfuzz.sweep` takes: the example's name, or ``build(params) -> Scenario``."""
        if self.is_example:
            return self.spec
        return _SweepSource(self)

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        # a worker process loads the file again (the function itself need not pickle)
        return (load_builder, (self.spec,))

    def __repr__(self) -> str:
        return f"ScenarioBuilder({self.spec!r})"


class _SweepSource:
    """``params -> Scenario`` for :func:`hysfuzz.sweep` (picklable: the builder reloads by its spec)."""

    def __init__(self, builder: ScenarioBuilder) -> None:
        self.builder = builder
        self.name = builder.name

    def __call__(self, params: dict[str, Any]) -> Scenario:
        return self.builder(**params)


def _split(spec: str) -> tuple[str, str]:
    left, sep, right = spec.rpartition(":")
    if sep and right.isidentifier() and left and not (len(left) == 1 and left.isalpha()):  # not "C:\\..." alone
        return left, right
    if spec.endswith(".py"):
        return spec, "build"
    raise ParameterError(f"example must be one of {sorted(_examples.EXAMPLES)}, or your own FILE.py:FUNCTION or "
                         f"package.module:FUNCTION (got {spec!r})")


def _load_file(path_text: str) -> tuple[Any, str]:
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise ParameterError(f"scenario file {path_text!r} does not exist (or is not a file)")
    full = str(path.resolve())
    digest = hashlib.sha1(full.encode()).hexdigest()[:10]
    stem = "".join(ch if ch.isalnum() else "_" for ch in path.stem)
    modname = f"_hysfuzz_user_{stem}_{digest}"
    spec = importlib.util.spec_from_file_location(modname, full)
    if spec is None or spec.loader is None:
        raise ParameterError(f"scenario file {path_text!r} cannot be loaded as Python (it must end in .py)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[modname] = module  # so that dataclasses, pickling by reference and relative look-ups work
    try:
        with user_code(path.resolve().parent):
            spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:
        sys.modules.pop(modname, None)
        raise _user_error(exc, full, path_text, f"loading {path_text}") from exc
    return module, full


def _load_module(modname: str) -> tuple[Any, str | None]:
    try:
        found = importlib.util.find_spec(modname)
    except (ImportError, ValueError) as exc:
        raise ParameterError(f"scenario module {modname!r} cannot be found ({_one_line(str(exc))})") from None
    if found is None:
        raise ParameterError(f"scenario module {modname!r} cannot be found (is it installed or on PYTHONPATH?)")
    origin = found.origin if found.origin and os.path.exists(found.origin) else None
    try:
        with user_code():
            module = importlib.import_module(modname)
    except (Exception, SystemExit) as exc:
        raise _user_error(exc, origin, origin or modname, f"importing {modname}") from exc
    return module, origin


def load_builder(spec: str) -> ScenarioBuilder:
    """The scenario builder named by ``spec`` (module docstring), loaded but not called.

    Parameters
    ----------
    spec : str
        ``"example1"``..``"example3"``, ``"path/to/file.py:build"`` (``"file.py"`` means ``:build``) or
        ``"package.module:build"``.

    Returns
    -------
    ScenarioBuilder

    Raises
    ------
    ParameterError
        ``spec`` names nothing that exists (no such file, module or function).
    UserCodeError
        Loading the user's file or module raised; the message names the file and line.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ParameterError(f"scenario must be a non-empty string (got {spec!r})")
    spec = spec.strip()
    if is_example(spec):
        return ScenarioBuilder(spec, _examples.EXAMPLES[spec], None, spec)
    where, func = _split(spec)
    is_file = where.endswith(".py") or os.sep in where or "/" in where or Path(where).is_file()
    if is_file:
        module, filename = _load_file(where)
        shown, folder = where, os.path.dirname(filename)
    else:
        module, filename = _load_module(where)
        shown, folder = filename or where, None
    fn = getattr(module, func, None)
    if fn is None:
        public = sorted(k for k, v in vars(module).items() if callable(v) and not k.startswith("_")
                        and getattr(v, "__module__", None) == module.__name__)
        raise ParameterError(f"{where} has no function {func!r} (its functions: {public})")
    if not callable(fn):
        raise ParameterError(f"{where}:{func} must be a function returning a Scenario (got {type(fn).__name__})")
    return ScenarioBuilder(spec, fn, filename, shown, folder)


def load_scenario(spec: str | Scenario, **kwargs: Any) -> Scenario:
    """The scenario named by ``spec`` (see :func:`load_builder`), built with ``kwargs``; a Scenario is returned
    as it is."""
    if isinstance(spec, Scenario):
        if kwargs:
            raise ParameterError(f"a ready Scenario takes no parameters (got {sorted(kwargs)})")
        return spec
    return load_builder(spec)(**kwargs)
