"""The ``hysfuzz`` group and what every verb shares: ``hysfuzz <verb> ...`` (also ``python -m hysfuzz``).

The CLI is thin: every verb parses its options, calls the library and prints the result.

Conventions shared by every verb
--------------------------------
* Exit statuses: 0 done; 1 a check the verb ran failed (``codegen --verify``, ``design --scenario``); 2 bad input
  or an error (one line on stderr, below); 130 interrupted (Ctrl-C: one line ``hysfuzz <verb>: interrupted``).
* Any :class:`~hysfuzz.errors.HysfuzzError` raised by a verb is printed as ONE line on stderr,
  ``hysfuzz <verb>: error: <message>``, and the exit status is 2 (no traceback). This is done once,
  in :class:`HysfuzzGroup`; click's own usage errors keep click's format and exit status 2. With
  ``hysfuzz --debug <verb> ...`` the error propagates instead, with its full traceback (for an error in a
  user's scenario file, the traceback of the user's code is chained to it).
* Every verb that takes a scenario accepts an example name or the user's own ``FILE.py:FUNCTION`` /
  ``package.module:FUNCTION`` (:func:`load_scenario_arg`, one resolver: :mod:`hysfuzz.scenario_loader`).
* Options that take a list of numbers (``--k 10 1``) are declared with ``cls=NumberListOption``:
  the option consumes every following token that reads as a number, up to the next token that
  does not (an option such as ``--q``, or ``--``). ``--k 10 --k 1`` and ``--k 10,1`` mean the
  same. Negative numbers are fine (``--k -1 1``). A verb with such an option cannot also take a
  numeric positional argument right after it.

Adding a verb: a module ``hysfuzz/cli/<verb>.py`` that does::

    from .base import main

    @main.command()
    @click.option(...)
    def verb(...):
        ...

and is imported in ``hysfuzz/cli/__init__.py``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from importlib import metadata
from typing import Any

import click

from .._io import atomic_write, dumps
from .._text import bound, complex_num, num
from ..errors import HysfuzzError

__all__ = ["main", "HysfuzzGroup", "HysfuzzCommand", "NumberListOption", "write_json", "echo_json", "cli_words",
           "T_HELP", "DT_HELP", "QUIET_HELP", "load_scenario_arg", "SCENARIO_METAVAR", "Summary",
           "num", "bound", "complex_num"]


#: help texts of the options every verb spells alike
T_HELP = "Horizon (s) [default: the example's, 20]."
DT_HELP = "Sample time (sampled mode) or output grid step (continuous mode), s."
QUIET_HELP = "No progress bar or progress lines on stderr."

#: the metavar of a scenario argument
SCENARIO_METAVAR = "EXAMPLE|FILE.py:FUNC|MODULE:FUNC"


def _version() -> str:
    try:
        return metadata.version("hysfuzz")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0.1.0+unknown"


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _is_complex(token: str) -> bool:
    try:
        complex(token.replace(" ", ""))
    except ValueError:
        return False
    return True


class NumberListOption(click.Option):
    """An option taking one or more numbers: ``--k 10 1``, ``--k 10 --k 1`` or ``--k 10,1``.

    Declared with ``multiple=True``; :class:`HysfuzzCommand` rewrites ``--k 10 1`` into
    ``--k 10 --k 1`` before click parses the arguments, and the values are split on commas here.
    The callback returns a tuple of floats (or of complex numbers with ``complex_values=True``),
    empty if the option was not given.
    """

    def __init__(self, *args: Any, complex_values: bool = False, **kwargs: Any) -> None:
        kwargs["multiple"] = True
        kwargs.setdefault("type", str)
        kwargs.setdefault("metavar", "X [X ...]")
        super().__init__(*args, **kwargs)
        self.complex_values = complex_values

    def is_number(self, token: str) -> bool:
        """True if ``token`` (possibly a comma list) reads as numbers for this option."""
        check = _is_complex if self.complex_values else _is_float
        parts = [p for p in token.split(",") if p.strip()]
        return bool(parts) and all(check(p.strip()) for p in parts)

    def type_cast_value(self, ctx: click.Context, value: Any) -> tuple:
        raw = super().type_cast_value(ctx, value) or ()
        out: list[Any] = []
        conv: Callable[[str], Any] = (
            (lambda s: complex(s.replace(" ", ""))) if self.complex_values else float
        )
        for item in raw:
            for part in str(item).split(","):
                part = part.strip()
                if not part:
                    continue
                try:
                    out.append(conv(part))
                except ValueError:
                    raise click.BadParameter(
                        f"{part!r} is not a number", ctx=ctx, param=self
                    ) from None
        return tuple(out)


class HysfuzzCommand(click.Command):
    """A click command that lets :class:`NumberListOption` options consume several tokens."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        greedy: dict[str, NumberListOption] = {}
        for p in self.get_params(ctx):
            if isinstance(p, NumberListOption):
                for name in p.opts:
                    greedy[name] = p
        out: list[str] = []
        i = 0
        while i < len(args):
            tok = args[i]
            if tok == "--":
                out.extend(args[i:])
                break
            name, eq, first = tok.partition("=")
            opt = greedy.get(name)
            if opt is None:
                out.append(tok)
                i += 1
                continue
            out.append(tok)
            i += 1
            if not eq:
                if i < len(args):  # the first value is taken whatever it looks like
                    out.append(args[i])
                    i += 1
            while i < len(args) and opt.is_number(args[i]):
                out.extend([name, args[i]])
                i += 1
        return super().parse_args(ctx, out)


class HysfuzzGroup(click.Group):
    """The ``hysfuzz`` group: turns a :class:`HysfuzzError` of any verb into one line and status 2.

    Its verbs are :class:`HysfuzzCommand` by default.
    """

    command_class = HysfuzzCommand

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:  # Ctrl-C anywhere (the user's code too): one line and 130, not "Aborted!" 1
            if ctx.find_root().params.get("debug"):
                import traceback

                traceback.print_exc()
            click.echo(f"{self._where(ctx)}: interrupted", err=True)
            ctx.exit(130)
        except (HysfuzzError, OSError) as exc:
            if ctx.find_root().params.get("debug"):
                raise
            sub = self.get_command(ctx, ctx.invoked_subcommand) if ctx.invoked_subcommand else None
            if isinstance(exc, HysfuzzError):
                msg = str(exc)
            else:  # an OS error no check foresaw: the path and the reason (what was being done is not known)
                path = exc.filename if exc.filename is not None else ""
                msg = f"{path}: {exc.strerror or exc}" if path else (exc.strerror or str(exc))
            msg = cli_words(" ".join(msg.split()), sub)  # one line, whatever the message, in the CLI's words
            click.echo(f"{self._where(ctx)}: error: {msg}", err=True)
            ctx.exit(2)

    @staticmethod
    def _where(ctx: click.Context) -> str:
        """``hysfuzz <verb>`` (``hysfuzz study hysteresis``): who speaks in a one-line message."""
        return f"{ctx.command_path} {ctx.invoked_subcommand}" if ctx.invoked_subcommand else ctx.command_path


_API_FLAGS = re.compile(r"\b(force|resume)=True\b")
_LEAD = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?=(:| must | is | exceeds ))")


def cli_words(msg: str, command: click.Command | None) -> str:
    """An API error message in the CLI's words: ``force=True`` -> ``--force``; a leading parameter name -> its option.

    ``T must be positive`` becomes ``--T must be positive`` when the command has an option for ``T``.
    """
    msg = _API_FLAGS.sub(lambda m: f"--{m.group(1)}", msg)
    if command is None:
        return msg
    opts = {}
    for p in command.params:
        if isinstance(p, click.Option) and p.name:
            longs = [o for o in p.opts if o.startswith("--")]
            if longs:
                opts[p.name] = longs[0]
                opts.setdefault(longs[0].lstrip("-").replace("-", "_"), longs[0])
    m = _LEAD.match(msg)
    if m and m.group(1) in opts:
        msg = opts[m.group(1)] + msg[m.end(1):]
    return msg


@click.group(
    name="hysfuzz", cls=HysfuzzGroup, context_settings={"help_option_names": ["-h", "--help"]}
)
@click.version_option(_version(), "--version", prog_name="hysfuzz")
@click.option("--debug", is_flag=True, help="Show the full traceback of an error (e.g. in your scenario file).")
def main(debug: bool) -> None:
    """Adaptive fuzzy control (IAFC) of nonlinear systems with backlash-like hysteresis.

    Every verb that takes a scenario accepts example1, example2, example3, or your own scenario as
    FILE.py:FUNCTION or package.module:FUNCTION, a function returning a hysfuzz.Scenario.
    """


def load_scenario_arg(spec: str, **kwargs: Any) -> Any:
    """The Scenario named on the command line (see :mod:`hysfuzz.scenario_loader`), built with ``kwargs``."""
    from ..scenario_loader import load_scenario

    return load_scenario(spec, **kwargs)

class Summary:
    """What a verb prints on stdout: rendered first (inside the verb's staging), printed when everything succeeded.

    The one text-output path of the verbs: a verb renders its result with :meth:`render` (its JSON object with
    ``--json``, else its lines, whose numbers are written with :func:`hysfuzz._text.num` / :func:`~hysfuzz._text.bound`)
    *before* its ``--out`` files are moved into place, and :meth:`echo` prints it afterwards. A summary that cannot
    be rendered therefore fails the verb before any file is committed.
    """

    def __init__(self, as_json: bool) -> None:
        self.as_json = as_json
        self.text: str | None = None

    def render(self, obj: Callable[[], Any], lines: Callable[[], list[str]]) -> None:
        """Render ``obj()`` as one line of strict JSON (``--json``) or ``lines()`` as text."""
        self.text = dumps(obj()) if self.as_json else "\n".join(lines())

    def echo(self) -> None:
        """Print what :meth:`render` rendered (nothing if it was not called)."""
        if self.text is not None:
            click.echo(self.text)


def write_json(path: Any, obj: Any, force: bool) -> None:
    """Write ``obj`` as strict JSON (NaN and inf as null) to ``path``, atomically."""
    text = dumps(obj, indent=1) + "\n"
    atomic_write(path, lambda fh: fh.write(text), binary=False, force=force)


def echo_json(obj: Any) -> None:
    """Print ``obj`` as one line of strict JSON (NaN and inf as null; never a bare NaN)."""
    click.echo(dumps(obj))
