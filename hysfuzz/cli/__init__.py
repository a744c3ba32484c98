"""Command-line interface: ``hysfuzz <verb> ...`` (also ``python -m hysfuzz``).

The CLI is thin: every verb parses its options, calls the library and prints the result. The group and what
every verb shares (one-line errors, number-list options) live in :mod:`hysfuzz.cli.base`; each verb has its
own module (:mod:`hysfuzz.cli.run`, :mod:`hysfuzz.cli.sweep`, ...), registered on :data:`main` on import.
"""

from __future__ import annotations

from . import codegen, design, identify, reproduce, run, study, sweep  # noqa: F401  (registers the verbs on main)
from .base import HysfuzzCommand, HysfuzzGroup, NumberListOption, main

__all__ = ["main", "HysfuzzGroup", "HysfuzzCommand", "NumberListOption"]
