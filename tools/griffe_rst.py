"""Griffe extension: the docstrings' reST roles and ``.. math::`` directives as Markdown the site renders (#17).

The docstrings are numpydoc, written for Sphinx: maths as ``:math:`x``` and ``.. math::`` blocks, cross-references
as ``:func:`name```, ``:meth:``, ``:attr:``, ``:class:``, ``:mod:``, ``:data:``, ``:obj:``, ``:exc:``.
mkdocstrings renders docstrings as Markdown, where those are literal text. Rather than rewriting the docstrings
(the source stays Sphinx-compatible), this extension rewrites each docstring's text once the package is loaded,
before mkdocstrings parses it:

* ``:math:`x``` becomes ``$x$`` and a ``.. math::`` block becomes a ``$$ ... $$`` block: pymdownx.arithmatex
  (``generic: true``) turns them into ``\\(x\\)`` / ``\\[x\\]`` spans that MathJax typesets;
* a cross-reference role becomes ``[`name`][hysfuzz.module.name]``, resolved by mkdocs-autorefs, when the name
  resolves (as Sphinx would: in the docstring owner's scope, then its parents', then as an absolute path; aliases
  followed to the object's canonical path) to an object the API reference renders, or to the nearest rendered
  parent (an attribute documented in its class's ``Attributes`` section links to the class). A name outside
  the package (numpy, casadi, ...) or not rendered (private, the CLI module) becomes code: there is no network
  at build time for other projects' inventories. A name that resolves nowhere is logged as a warning, which
  fails ``mkdocs build --strict``.

Which objects are rendered is read from the ``::: identifier`` lines of the docs pages (with their
``members: false`` option), mirroring the handler's options in mkdocs.yml (public members with docstrings).
"""

from __future__ import annotations

import builtins
import logging
import re
from pathlib import Path
from typing import Any

import griffe

DOCS = Path(__file__).resolve().parent.parent / "docs"

LOGGER = logging.getLogger("mkdocs.plugins.hysfuzz.griffe_rst")

ROLE = re.compile(r":(?:py:)?(math|func|meth|attr|class|mod|data|obj|exc|const):`([^`]+)`")
DIRECTIVE = re.compile(r"^(?P<indent>[ \t]*)\.\. math::[ \t]*(?P<first>.*)$")
TITLED = re.compile(r"^(?P<title>.*?)\s*<(?P<target>[^<>]+)>$")
IDENTIFIER = re.compile(r"^:::\s+(?P<id>[\w.]+)\s*$")


def rendered_identifiers(docs: Path = DOCS) -> dict[str, bool]:
    """``{identifier: members_rendered}`` for every ``::: identifier`` of the docs pages."""
    out: dict[str, bool] = {}
    for page in sorted(docs.rglob("*.md")):
        lines = page.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            m = IDENTIFIER.match(line)
            if not m:
                continue
            options = []
            for nxt in lines[i + 1:]:
                if nxt.strip() and not nxt.startswith((" ", "\t")):
                    break
                options.append(nxt.strip())
            out[m["id"]] = out.get(m["id"], False) or "members: false" not in options
    return out


def convert_math(text: str) -> str:
    """``:math:`x``` to ``$x$`` and ``.. math::`` blocks to ``$$`` blocks (kept at the directive's indent)."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = DIRECTIVE.match(lines[i])
        if not m:
            out.append(lines[i])
            i += 1
            continue
        indent = m["indent"]
        body = [m["first"].strip()] if m["first"].strip() else []
        i += 1
        block: list[str] = []
        while i < len(lines) and (not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > len(indent)):
            block.append(lines[i])
            i += 1
        while block and not block[-1].strip():
            block.pop()
        if block:
            depth = min(len(b) - len(b.lstrip()) for b in block if b.strip())
            body += [b[depth:].rstrip() for b in block]
        body = [b for b in body if b.strip()]  # a blank line would end the Markdown block
        if out and out[-1].strip():
            out.append("")
        out += [indent + "$$", *(indent + b for b in body), indent + "$$", ""]
        if i < len(lines) and not lines[i].strip():
            i += 1
    return "\n".join(out)


def _members(obj: Any) -> dict[str, Any]:
    """An object's members, a class's inherited ones included (``:meth:`step_function``` in a subclass)."""
    if obj.is_class:
        try:
            return obj.all_members
        except Exception:  # noqa: BLE001 - a base griffe cannot resolve: fall back to the class's own members
            return obj.members
    return obj.members


class ReSTRoles(griffe.Extension):
    """Rewrite reST maths and cross-reference roles in every docstring of a loaded package (see the module)."""

    def __init__(self, docs: str | None = None) -> None:
        super().__init__()
        self.docs = Path(docs) if docs else DOCS
        self.identifiers = rendered_identifiers(self.docs)
        self.unresolved: list[tuple[str, str]] = []

    # -- lookup ------------------------------------------------------------------------------------------------
    def _lookup(self, path: str, depth: int = 0) -> tuple[Any, str | None]:
        """(object, None) inside the loaded packages, (None, path) outside them, (None, None) if missing."""
        parts = path.split(".")
        if depth > 20 or parts[0] not in self.collection:
            return None, path
        obj = self.collection[parts[0]]
        for k, part in enumerate(parts[1:], start=1):
            obj, ext = self._follow(obj, depth)
            if obj is None:
                return None, (ext + "." + ".".join(parts[k:])) if ext else None
            members = _members(obj)
            if part not in members:
                return None, None
            obj = members[part]
        return self._follow(obj, depth)

    def _follow(self, obj: Any, depth: int) -> tuple[Any, str | None]:
        if not obj.is_alias:
            return obj, None
        return self._lookup(obj.target_path, depth + 1)

    def _resolve(self, role: str, name: str, owner: Any) -> tuple[Any, str | None]:
        first, _, rest = name.partition(".")
        scope = owner if (owner.is_class or owner.is_module) else owner.parent
        while scope is not None:
            if first in _members(scope):
                obj, ext = self._follow(_members(scope)[first], 0)
                if obj is None:
                    return None, (ext + "." + rest if rest else ext) if ext else None
                return self._lookup(obj.path + ("." + rest if rest else "")) if rest else (obj, None)
            scope = scope.parent
        if "." not in name and not (role == "mod" or hasattr(builtins, name)):
            return None, None  # a bare name found in no scope: a typo or a renamed object, not another project's
        return self._lookup(name)

    # -- what the API reference renders ------------------------------------------------------------------------
    def _rendered(self, obj: Any) -> bool:
        if any(p.startswith("_") for p in obj.path.split(".")):
            return False
        if self.identifiers.get(obj.path) is not None:
            return True
        module = obj.parent
        while module is not None and not module.is_module:
            if not module.has_docstrings:
                return False
            module = module.parent
        return bool(module is not None and self.identifiers.get(module.path) and obj.has_docstrings)

    def _link(self, role: str, target: str, title: str | None, owner: Any) -> str:
        short = target.startswith("~")
        name = target.lstrip("~.")
        shown = title or (name.rsplit(".", 1)[-1] if short else name)
        code = f"`{shown}`"
        obj, ext = self._resolve(role, name, owner)
        if obj is not None and obj.is_module and role in ("func", "class", "exc", "data", "obj"):
            # ``hysfuzz.simulate`` names the function the package exports, not the module it lives in
            leaf = name.rsplit(".", 1)[-1]
            if leaf in _members(obj):
                obj, ext = self._follow(obj.members[leaf], 0)
        if obj is None:
            if ext is None:
                self.unresolved.append((owner.path, f":{role}:`{target}`"))
                LOGGER.warning("hysfuzz docstrings: %s in %s resolves to nothing", f":{role}:`{target}`", owner.path)
            return code
        while not self._rendered(obj):
            if obj.is_module or obj.parent is None or obj.parent.is_module:
                return code  # not in the API reference (private, or a module it does not render)
            obj = obj.parent  # an attribute documented in its class's docstring: link to the class
        return f"[{code}][{obj.path}]"

    def convert(self, text: str, owner: Any) -> str:
        """The docstring ``text`` of ``owner`` with maths and cross-references as Markdown."""

        def role(m: re.Match) -> str:
            kind, content = m[1], m[2]
            if kind == "math":
                return f"${content.strip()}$"
            t = TITLED.match(content)
            return self._link(kind, t["target"] if t else content, t["title"] if t else None, owner)

        return ROLE.sub(role, convert_math(text))

    # -- griffe hook -------------------------------------------------------------------------------------------
    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        if getattr(pkg, "_hysfuzz_rest_converted", False):
            return
        pkg._hysfuzz_rest_converted = True
        self.collection = pkg.modules_collection
        stack = [pkg]
        while stack:
            obj = stack.pop()
            if obj.docstring is not None:
                obj.docstring.value = self.convert(obj.docstring.value, obj)
            stack += [m for m in obj.members.values() if not m.is_alias]

    # griffe before 1.x named the hook on_package_loaded (griffe 2 has only on_package)
    on_package_loaded = on_package
