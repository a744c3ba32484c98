"""Where an export comes from (#14 item 7): versions, the git commit of a checkout, the call, the scenario's hash.

Written into ``manifest.json`` (``"provenance"``) and the banner of every generated file. Nothing in it depends
on the time, so exporting twice with the same call gives identical files.
"""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["provenance", "git_commit", "scenario_hash"]


def _version(dist: str, fallback: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return fallback


def git_commit() -> str | None:
    """The commit of the git checkout hysfuzz is imported from (``+dirty`` with local changes), else None."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("+dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def scenario_hash(scenario: Any, plant_code: str = "") -> str | None:
    """SHA-256 of the scenario's specification.

    The scenario's value key when it has one (``scenario.key``, hysfuzz's frozen design objects); else the hash
    of its name, description, x0, u0, horizon, the representation of plant, hysteresis and reference, and the
    exported C of its plant and reference (``plant_code``), which fixes the dynamics to the last bit.
    """
    if scenario is None:
        return None
    key = _key(scenario)
    if key:
        return key
    spec = {"name": scenario.name, "description": scenario.description, "x0": np.asarray(scenario.x0).tolist(),
            "u0": float(scenario.u0), "T": float(scenario.T), "plant": repr(scenario.plant),
            "hysteresis": repr(scenario.plant.hysteresis), "reference": repr(scenario.reference)}
    text = json.dumps(spec, sort_keys=True) + "\0" + plant_code
    return hashlib.sha256(text.encode()).hexdigest()


def _key(obj: Any) -> str | None:
    try:
        k = getattr(obj, "key", None)
    except Exception:  # a symbolic template (Controller.parametric) has no key
        return None
    return k if isinstance(k, str) else None


def provenance(invocation: str, scenario: Any = None, plant_code: str = "", controller: Any = None
               ) -> dict[str, Any]:
    """The provenance record of an export (the controller's value key too, when it has one)."""
    return {
        "hysfuzz_version": _version("hysfuzz", "0.1.0"), "git_commit": git_commit(),
        "python_version": platform.python_version(), "numpy_version": np.__version__,
        "casadi_version": ca.__version__, "invocation": invocation,
        "scenario_sha256": scenario_hash(scenario, plant_code), "controller_sha256": _key(controller),
    }
