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

__all__ = ["render", "c_array", "c_comment"]


def c_comment(text: str) -> str:
    """Text safe inside a C block comment (``*/`` and ``/*`` broken up)."""
    return text.replace("*/", "* /").replace("/*", "/ *")


def c_array(values: Any, per_line: int = 4) -> str:
    """The reals of ``values`` as a C initializer list (``%.17g``, so they round-trip; ``per_line`` a row)."""
    items = [f"{float(v):.17g}" for v in np.asarray(values, dtype=float).ravel()]
    items = [s if any(ch in s for ch in ".eninf") else s + ".0" for s in items]
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n    ".join(rows)


@cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FunctionLoader(_load), autoescape=False, keep_trailing_newline=True, trim_blocks=True,
        undefined=jinja2.StrictUndefined,
    )
    env.filters.update(fmt=format, c_array=c_array, comment=c_comment)
    return env


def _load(template: str) -> str:
    return resources.files(__package__).joinpath("templates").joinpath(template).read_text(encoding="utf-8")


def render(template: str, **context: Any) -> str:
    """Render the template file ``templates/<template>`` with ``context`` (every placeholder must be given)."""
    return _environment().get_template(template).render(**context)
