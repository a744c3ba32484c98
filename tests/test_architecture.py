"""The package map of docs/architecture.md is true: imports flow one way, and every top-level module is on it."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hysfuzz"


def _floors() -> dict[str, int]:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\|\s*(\d+)\s*\|\s*`([\w]+)`\s*\|", text, re.M)
    assert rows, "no floor table found in docs/architecture.md"
    return {name: int(floor) for floor, name in rows}


def _top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(path: Path, root: Path = ROOT) -> set[str]:
    """Top-level hysfuzz modules that ``path`` (a file below ``root``/hysfuzz) imports, relatively or absolutely."""
    pkg = list(path.relative_to(root).with_suffix("").parts)[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        targets: list[str] = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                if node.module:
                    targets = [".".join([*base, node.module])]
                else:
                    targets = [".".join([*base, a.name]) for a in node.names]
            elif node.module:
                targets = [node.module]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        out.update(_top(t) for t in targets if t.startswith("hysfuzz."))
    return out


def _modules() -> dict[str, list[Path]]:
    mods: dict[str, list[Path]] = {}
    for f in sorted(PKG.rglob("*.py")):
        rel = f.relative_to(PKG)
        if rel.parts == ("__init__.py",):
            continue
        name = rel.parts[0].removesuffix(".py")
        mods.setdefault(name, []).append(f)
    return mods


def test_every_top_level_module_is_on_the_map():
    floors = _floors()
    missing = sorted(set(_modules()) - set(floors))
    assert not missing, f"add these modules to the floor table of docs/architecture.md: {missing}"
    stale = sorted(set(floors) - set(_modules()))
    assert not stale, f"docs/architecture.md lists modules that do not exist: {stale}"


def test_imports_flow_down_the_floors():
    floors = _floors()
    bad = []
    for name, files in _modules().items():
        for f in files:
            for dep in _imports(f):
                if dep == name or dep == "__init__":
                    continue
                if floors.get(dep, 99) >= floors[name]:
                    bad.append(f"{f.relative_to(ROOT)} (floor {floors[name]}) imports {dep} (floor {floors.get(dep)})")
    assert not bad, "imports that go up or sideways:\n" + "\n".join(bad)


def test_the_check_catches_an_upward_import(tmp_path):
    # The checker must be able to fail: a floor-2 module importing the simulation (floor 6) is seen, relative
    # (``from .simulation``, ``from ..simulation``) and absolute.
    fake = tmp_path / "hysfuzz" / "fuzzy" / "core.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("from ..simulation import simulate\nimport hysfuzz.sweeps\nfrom . import helpers\n")
    assert _imports(fake, tmp_path) == {"simulation", "sweeps", "fuzzy"}
    assert _floors()["simulation"] > _floors()["fuzzy"]


def test_nothing_below_the_plots_floor_imports_matplotlib():
    floors = _floors()
    low = [f for name, files in _modules().items() if floors[name] < floors["plots"] for f in files]
    bad = [str(f.relative_to(ROOT)) for f in low
           if re.search(r"^\s*(import matplotlib|from matplotlib)", f.read_text(encoding="utf-8"), re.M)]
    assert not bad, f"matplotlib imported below the plots floor: {bad}"
