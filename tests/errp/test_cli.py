"""The ``errp`` console script: help, version, and the subcommands later work fills."""

import subprocess
import sys
from pathlib import Path

import pytest

from errp import __version__
from errp.cli import SUBCOMMANDS, build_parser, main

ERRP = Path(sys.executable).parent / "errp"


def test_the_console_script_is_installed_and_prints_its_version():
    result = subprocess.run([str(ERRP), "--version"], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == f"errp {__version__}"


def test_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    help_text = capsys.readouterr().out
    for name in ("serve", "simulate", "decode", "rl", "reproduce", "rig", "upload"):
        assert name in help_text
    assert {name for name, _, _ in SUBCOMMANDS} >= {"simulate", "decode", "rl", "rig", "upload"}


def test_every_subcommand_has_its_own_help(capsys):
    parser = build_parser()
    for name, _, _ in SUBCOMMANDS:
        with pytest.raises(SystemExit) as exit_info:
            parser.parse_args([name, "--help"])
        assert exit_info.value.code == 0
        assert f"errp {name}" in capsys.readouterr().out


def test_no_command_prints_help_and_succeeds(capsys):
    assert main([]) == 0
    assert "usage: errp" in capsys.readouterr().out


def test_every_listed_subcommand_is_provided_by_its_module():
    from errp.cli import build_parser
    from rig.cli import RIG_SUBCOMMANDS

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(commands) == {name for name, _, _ in SUBCOMMANDS}
    rig_commands = commands["rig"]._subparsers._group_actions[0].choices
    assert set(rig_commands) == {name for name, _, _ in RIG_SUBCOMMANDS}


def test_a_listed_subcommand_without_its_adder_fails_at_once():
    import argparse

    from errp.subcommands import add_subcommands

    subparsers = argparse.ArgumentParser().add_subparsers()
    with pytest.raises(ImportError, match=r"errp.paths has no add_nothing_parser\(\)"):
        add_subcommands(subparsers, [("nothing", "errp.paths", "a throwaway")])
