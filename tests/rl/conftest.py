"""Shared fixtures of the RL tests: a tiny maze and fast agent settings."""

from __future__ import annotations

import pytest
import torch

from rl.settings import BDQNSettings, Settings, ShapingSettings

TINY_LAYOUT = ["000000", "011110", "000010", "000010", "000000"]
"""A 7-step corridor: start (1, 1), target (3, 4)."""
TINY_ENV = {"layout": TINY_LAYOUT, "start": (1, 1), "target": (3, 4)}


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)


def fast_bdqn(**changes) -> BDQNSettings:
    """Agent settings for tests: the defaults with a small buffer and early learning."""
    values = {
        "buffer_size": 2000,
        "learning_starts": 50,
        "target_update_period": 100,
        "thompson_period": 1,
        "posterior_update_period": 20,
        "train_frequency": 4,
    }
    values.update(changes)
    return BDQNSettings(**values)


def tiny_settings(**changes) -> Settings:
    """A short run on the tiny maze (30-step limit)."""
    values = {
        "env_kwargs": dict(TINY_ENV),
        "max_episode_steps": 30,
        "max_episodes": 40,
        "seeds": (0,),
        "bdqn": fast_bdqn(),
        "shaping": ShapingSettings(epochs=150, n_random_transitions=300),
    }
    values.update(changes)
    return Settings(**values)


@pytest.fixture
def tiny():
    """Factory of tiny-maze settings: ``tiny(**changes) -> Settings``."""
    return tiny_settings


@pytest.fixture
def fast():
    """Factory of fast agent settings: ``fast(**changes) -> BDQNSettings``."""
    return fast_bdqn
