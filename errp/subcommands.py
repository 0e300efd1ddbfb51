"""The one subcommand loader of ErrP Lab's command lines (``errp`` and ``errp rig``).

A subcommand lives beside the code it drives: its module exposes
``add_<name>_parser(subparsers)`` (dashes in the name become underscores), which adds its
parser and sets ``func(args) -> int``. A table names each subcommand, its module and a
one-line help; a module that lacks its adder is a programming error, reported at once.
"""

from __future__ import annotations

import argparse
import importlib
import re
from collections.abc import Sequence

Subcommand = tuple[str, str, str]
"""``(name, module providing it, one-line help)``."""


def add_subcommands(subparsers: argparse._SubParsersAction, table: Sequence[Subcommand]) -> None:
    """Add every subcommand of ``table`` to ``subparsers`` by calling its module's adder."""
    for name, module_name, _help in table:
        adder_name = f"add_{name.replace('-', '_')}_parser"
        adder = getattr(importlib.import_module(module_name), adder_name, None)
        if adder is None:
            raise ImportError(f"{module_name} has no {adder_name}() for the subcommand {name!r}")
        adder(subparsers)


def plain_text(docstring: str) -> str:
    """A module docstring as ``--help`` shows it: reStructuredText's ````literal```` and
    ``:role:`name``` markup written as plain text (``'literal'``, ``name``)."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", docstring)
    return re.sub(r"``([^`]+)``", r"'\1'", text).strip()
