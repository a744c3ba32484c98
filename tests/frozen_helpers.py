"""The frozen objects the examples build, and the arrays they hand out (tests/test_immutable.py,
tests/test_validation.py): found by walking the objects, so a new class or attribute is covered without a list."""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Iterator, Mapping

import numpy as np

from hysfuzz import examples
from hysfuzz._frozen import Frozen
from hysfuzz.controllers.iafc import IAFC
from hysfuzz.design import design


def frozen_objects() -> tuple[list, list]:
    """Every frozen object the examples build (scenarios, plants, hysteresis, fuzzy bases, controllers, their
    frozen dataclasses), found by walking their attributes, plus the Design of every IAFC's k and Q."""
    seen: dict[int, object] = {}

    def walk(o):
        if isinstance(o, Frozen) or (dataclasses.is_dataclass(o) and not isinstance(o, type)):
            if id(o) not in seen:
                seen[id(o)] = o
                for v in vars(o).values():
                    walk(v)
        elif isinstance(o, (list, tuple)):
            for v in o:
                walk(v)
        elif isinstance(o, Mapping):
            for v in o.values():
                walk(v)

    scenarios = [build() for build in examples.EXAMPLES.values()]
    for sc in scenarios:
        walk(sc)
    for o in list(seen.values()):
        if isinstance(o, IAFC):
            walk(design(o.k, o.Q))
            walk(design(o.k, o.Q, strict=False))
    return scenarios, list(seen.values())


def array_attributes(o: object) -> Iterator[tuple[str, np.ndarray]]:
    """``(path, array)`` of every array an attribute, property or cached property of ``o`` hands out (also
    inside tuples, lists and dicts)."""
    def arrays(path, v):
        if isinstance(v, np.ndarray):
            yield path, v
        elif isinstance(v, (list, tuple)):
            for i, e in enumerate(v):
                yield from arrays(f"{path}[{i}]", e)
        elif isinstance(v, Mapping):
            for k, e in v.items():
                yield from arrays(f"{path}[{k!r}]", e)

    names = set(vars(o)) | {nm for nm in dir(type(o)) if nm != "key"
                            and isinstance(getattr(type(o), nm, None), (property, functools.cached_property))}
    for nm in sorted(names):
        try:
            v = getattr(o, nm)
        except Exception:  # a property that needs what this object lacks (e.g. a design without P)
            continue
        yield from arrays(nm, v)


def get_path(o: object, path: str) -> object:
    """The value at ``path`` (``name[0]['k']...``) of ``o``, fetched again."""
    nm, rest = re.match(r"(\w+)(.*)", path).groups()
    v = getattr(o, nm)
    for idx in re.findall(r"\[([^\]]+)\]", rest):
        v = v[eval(idx)]
    return v
