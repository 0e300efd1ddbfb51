"""The ``errp`` command line.

Each subcommand lives beside the code it drives (``eeg.cli``, ``rl.cli``, ``rig.cli``,
``errp.serve``); this module only assembles them. A package that provides a subcommand
exposes ``add_<name>_parser(subparsers)`` which adds its parser and sets
``func(args) -> int`` as the default. Heavy imports happen inside the handlers so that
``errp --help`` answers at once.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from errp import __version__

# (subcommand, module providing it, one-line help used while that module is not there yet)
SUBCOMMANDS: tuple[tuple[str, str, str], ...] = (
    ("serve", "errp.serve", "run the platform: private Redis + Celery worker + Daphne"),
    ("simulate", "eeg.cli", "simulate observation sessions of a cohort of virtual subjects"),
    ("decode", "eeg.cli", "train, cross-validate and apply the ErrP decoder"),
    ("rl", "rl.cli", "train a Bayesian DQN agent with implicit human feedback"),
    ("reproduce", "rl.cli", "reproduce the paper's results end to end"),
    ("rig", "rig.cli", "live sessions on an EEG rig: observe, virtual-subject, train"),
    ("upload", "rig.cli", "upload session files to an ErrP Lab server"),
)


def _not_available(name: str, module: str):
    def handler(args: argparse.Namespace) -> int:
        logging.getLogger("errp").error(
            "'errp %s' is not part of this version of ErrP Lab yet (it will live in %s).",
            name,
            module,
        )
        return 2

    return handler


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="errp",
        description=(
            "ErrP Lab: EEG error-related potentials as implicit human feedback for "
            "reinforcement learning. Run 'errp COMMAND --help' for the options of a command."
        ),
    )
    parser.add_argument("--version", action="version", version=f"errp {__version__}")
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name, help_text in SUBCOMMANDS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            # Only a module that does not exist yet is tolerated; a broken one must fail loudly.
            if error.name is None or not module_name.startswith(error.name):
                raise
            module = None
        adder = getattr(module, f"add_{name}_parser", None)
        if adder is not None:
            adder(subparsers)
        else:
            sub = subparsers.add_parser(
                name, help=f"{help_text} (not in this version yet)", description=help_text
            )
            sub.set_defaults(func=_not_available(name, module_name))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(args.verbose, 2)]
    if args.command == "serve":
        level = min(level, logging.INFO)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
