"""The one renderer of the exported C, Makefile and README: Jinja2 templates shipped in ``templates/``.

The templates are the generated files with ``{{ ... }}`` placeholders and a few ``{% if plant %}`` blocks
(``trim_blocks``: a line holding only a block tag leaves no empty line). Filters: ``fmt(spec)`` is Python's
``format(value, spec)``, ``c_array`` a C initializer list of reals, ``comment`` text safe in a C block comment.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from typing import Any

import jinja2
import numpy as np

__all__ = ["render", "c_array", "c_real", "c_real_array", "c_comment"]


def c_comment(text: str) -> str:
    """Text safe inside a C block comment (``*/`` and ``/*`` broken up)."""
    return text.replace("*/", "* /").replace("/*", "/ *")


def _c_inf(v: float, real: str) -> str | None:
    """``INFINITY`` of math.h for an infinite ``v`` (a float constant: cast for double, so that
    ``-Wdouble-promotion`` stays quiet), else None; NaN is refused (no silent wrong constant)."""
    if np.isnan(v):
        raise ValueError("a NaN has no C literal here")
    if np.isfinite(v):
        return None
    lit = "INFINITY" if real == "float" else "((double)INFINITY)"
    return lit if v > 0 else "-" + lit


def c_array(values: Any, per_line: int = 4) -> str:
    """The reals of ``values`` as a C initializer list (``%.17g``, so they round-trip; ``per_line`` a row;
    ``inf`` as math.h's ``INFINITY``)."""
    items = [_c_inf(float(v), "double") or f"{float(v):.17g}" for v in np.asarray(values, dtype=float).ravel()]
    items = [s if any(ch in s for ch in ".eninf") or "INF" in s else s + ".0" for s in items]
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n    ".join(rows)


def c_real(value: Any, real: str = "double") -> str:
    """One real as a C literal of type ``real``: ``%.17g`` for double, the float's ``%.9g`` with ``F`` for float
    (both round-trip), so that no double constant appears in a float build; ``inf`` is math.h's ``INFINITY``."""
    v = float(value)
    inf = _c_inf(v, real)
    if inf is not None:
        return inf
    if real == "float":
        s = f"{float(np.float32(v)):.9g}"
        suffix = "F"
    else:
        s, suffix = f"{v:.17g}", ""
    if not any(ch in s for ch in ".eninf"):
        s += ".0"
    return s + suffix


def c_real_array(values: Any, real: str = "double", per_line: int = 4) -> str:
    """The reals of ``values`` as a C initializer list of :func:`c_real` literals."""
    items = [c_real(v, real) for v in np.asarray(values, dtype=float).ravel()]
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n    ".join(rows)


@cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FunctionLoader(_load), autoescape=False, keep_trailing_newline=True, trim_blocks=True,
        undefined=jinja2.StrictUndefined,
    )
    env.filters.update(fmt=format, c_array=c_array, comment=c_comment,
                       c_real=jinja2.pass_context(lambda ctx, v: c_real(v, ctx.get("real", "double"))),
                       c_real_array=jinja2.pass_context(lambda ctx, v: c_real_array(v, ctx.get("real", "double"))))
    return env


def _load(template: str) -> str:
    return resources.files(__package__).joinpath("templates").joinpath(template).read_text(encoding="utf-8")


def render(template: str, **context: Any) -> str:
    """Render the template file ``templates/<template>`` with ``context`` (every placeholder must be given)."""
    return _environment().get_template(template).render(**context)
