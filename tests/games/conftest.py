"""Shared fixtures for the games tests."""

from __future__ import annotations

import gymnasium as gym
import pytest

import games

GAME_NAMES = tuple(games.ENV_IDS)


@pytest.fixture(params=GAME_NAMES)
def game(request: pytest.FixtureRequest) -> str:
    """Each game name in turn."""
    return request.param


@pytest.fixture
def make_env():
    """Factory: ``make_env(game, **kwargs)`` through ``gym.make``, closed after the test."""
    made: list[gym.Env] = []

    def factory(name: str, **kwargs) -> gym.Env:
        env = gym.make(games.env_id(name), **kwargs)
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()
