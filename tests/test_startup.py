"""``import hysfuzz`` and ``hysfuzz --help`` start at once: python-control, matplotlib, pandas and scipy's larger
modules are imported where used, never on import (the times: ``benchmarks/startup.py``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: what must not be imported on start-up: the packages by their top-level name, and scipy's larger modules
HEAVY = "{'control', 'matplotlib', 'pandas'}"
SCIPY_HEAVY = "{'scipy.signal', 'scipy.stats', 'scipy.integrate', 'scipy.optimize', 'scipy.interpolate'}"
REPORT = (f"import sys; print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY} "
          f"or m in {SCIPY_HEAVY}))")


def _python(code: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    return p.stdout.strip().splitlines()[-1]


def test_import_hysfuzz_imports_none_of_the_heavy_modules():
    assert _python("import hysfuzz; " + REPORT) == "[]"


def test_help_imports_none_of_the_heavy_modules():
    code = ("import sys, runpy; sys.argv = ['hysfuzz', '--help']\n"
            "try:\n    runpy.run_module('hysfuzz', run_name='__main__')\nexcept SystemExit:\n    pass\n" + REPORT)
    assert _python(code) == "[]"


def test_the_check_sees_a_heavy_import():
    # the same report after something imports python-control: it must list it
    assert "'control'" in _python("import hysfuzz, control; " + REPORT)


@pytest.mark.parametrize("name", ["IAFC", "simulate", "Scenario", "examples", "sweeps", "design", "__version__"])
def test_public_names_still_resolve(name):
    import hysfuzz

    assert getattr(hysfuzz, name) is not None
    assert name == "__version__" or name in hysfuzz.__all__


def test_every_public_name_resolves_and_unknown_names_fail():
    import hysfuzz

    for name in hysfuzz.__all__:
        getattr(hysfuzz, name)
    assert hysfuzz.design.design is not None and hysfuzz.simulation.simulate is hysfuzz.simulate
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        hysfuzz.nope  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute '_nope'"):
        hysfuzz._nope  # noqa: B018


def test_every_subpackage_is_an_attribute_as_before():
    # before the lazy names, `import hysfuzz` imported these as a side effect, and code reads them as attributes;
    # in a fresh interpreter, so that no other test has imported them first
    subs = ("controllers", "errors", "fuzzy", "hysteresis", "plant", "reference", "scenario", "plots",
            "reproduction", "study")
    code = (f"import importlib, hysfuzz; print(all(getattr(hysfuzz, s) is importlib.import_module('hysfuzz.' + s) "
            f"for s in {subs!r}) and hysfuzz.hysteresis.BacklashLike is hysfuzz.BacklashLike)")
    assert _python(code) == "True"


@pytest.mark.parametrize("verb", [[], ["run"], ["sweep"], ["codegen"], ["design"], ["identify"], ["reproduce"]])
def test_help_does_not_import_numpy(verb):
    """``hysfuzz --help`` imports every verb's module (cli/sweep.py imported numpy at module level): none of them
    imports numpy on import, so the help of the group and of each verb starts without it."""
    code = (f"import sys, runpy; sys.argv = ['hysfuzz', *{verb!r}, '--help']\n"
            "try:\n    runpy.run_module('hysfuzz', run_name='__main__')\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'numpy')[:3])")
    assert _python(code) == "[]"
