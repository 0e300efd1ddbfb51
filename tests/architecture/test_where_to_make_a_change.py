"""ARCHITECTURE.md's "where to make a change", shown true: a throwaway game, recording format
and CLI subcommand, each added where it says, work everywhere with nothing else changed.
(A throwaway job kind: tests/platform/jobs/test_job_kinds.py.)"""

from __future__ import annotations

import argparse
import sys
import types

import gymnasium as gym
import numpy as np
import pytest


class ToyEnv(gym.Env):
    """One step to the goal."""

    observation_space = gym.spaces.Discrete(2)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 1, float(action == 1), True, False, {}


def test_a_new_game_is_one_spec_in_the_registration_table():
    import games
    from games import registration
    from games.registration import GameSpec, register_game

    register_game("toy", GameSpec("errp/Toy-v0", ToyEnv, 5, 1.0))
    try:
        assert games.env_id("toy") == "errp/Toy-v0"
        env = games.make("toy")
        env.reset(seed=0)
        assert env.step(1)[1:3] == (1.0, True)
        assert env.spec.max_episode_steps == 5 and env.spec.reward_threshold == 1.0
        with pytest.raises(ValueError, match="registered already"):
            register_game("toy", GameSpec("errp/Toy-v0", ToyEnv, 5, 1.0))
    finally:
        for table in (
            registration.GAME_SPECS,
            registration.ENV_IDS,
            registration.MAX_EPISODE_STEPS,
        ):
            table.pop("toy", None)
        gym.registry.pop("errp/Toy-v0", None)


def test_a_new_recording_format_is_one_suffix_and_one_reader(tmp_path, monkeypatch):
    import mne

    import eeg.io
    from eeg.io.suffixes import READ_SUFFIXES

    def read_toy(path, **kwargs):
        data = np.loadtxt(path, ndmin=2)
        return mne.io.RawArray(data * 1e-6, mne.create_info(["Cz"], 256.0, "eeg"), verbose="error")

    monkeypatch.setitem(READ_SUFFIXES, ".toy", "toy")
    monkeypatch.setitem(eeg.io.READERS, "toy", read_toy)
    path = tmp_path / "session.toy"
    path.write_text(" ".join(["1.5"] * 512))
    raw = eeg.io.read_recording(path)
    assert raw.ch_names == ["Cz"] and raw.n_times == 512
    from recordings.services import upload_suffixes  # the upload service accepts it too

    assert upload_suffixes()[".toy"] == "toy"


def test_a_new_subcommand_is_one_row_in_the_table(monkeypatch, capsys):
    from errp import cli

    module = types.ModuleType("toy_cli")

    def add_toy_parser(subparsers: argparse._SubParsersAction) -> None:
        parser = subparsers.add_parser("toy", help="a throwaway")
        parser.set_defaults(func=lambda args: print("toy ran") or 0)

    module.add_toy_parser = add_toy_parser
    monkeypatch.setitem(sys.modules, "toy_cli", module)
    monkeypatch.setattr(cli, "SUBCOMMANDS", (*cli.SUBCOMMANDS, ("toy", "toy_cli", "a throwaway")))
    assert cli.main(["toy"]) == 0
    assert "toy ran" in capsys.readouterr().out
