"""The ``errp`` command line.

Each subcommand lives beside the code it drives (``eeg.cli``, ``rl.cli``, ``rig.cli``,
``errp.serve``); this module only lists them (:data:`SUBCOMMANDS`), and
:func:`errp.subcommands.add_subcommands` calls each module's ``add_<name>_parser``. Heavy imports happen inside the handlers so that
``errp --help`` answers at once.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from errp import __version__
from errp.subcommands import Subcommand, add_subcommands

SUBCOMMANDS: tuple[Subcommand, ...] = (
    ("serve", "errp.serve", "run the platform: private Redis + Celery worker + Daphne"),
    ("simulate", "eeg.cli", "simulate observation sessions of a cohort of virtual subjects"),
    ("decode", "eeg.cli", "train, cross-validate and apply the ErrP decoder"),
    ("rl", "rl.cli", "train a Bayesian DQN agent with implicit human feedback"),
    ("reproduce", "rl.cli", "reproduce the paper's results end to end"),
    ("rig", "rig.cli", "live sessions on an EEG rig: observe, virtual-subject, train"),
    ("upload", "rig.cli", "upload session files to an ErrP Lab server"),
)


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
    add_subcommands(subparsers, SUBCOMMANDS)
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
