"""Observation encodings and short runs on every game (symbolic and pixels)."""

from __future__ import annotations

import numpy as np
import pytest

from rl.envs import make_env, one_hot_states, rounds_to_win
from rl.experiment import train
from rl.settings import Settings


@pytest.mark.parametrize(
    ("observation", "shape"),
    [("onehot", (20,)), ("onehot_joint", (100,)), ("normalised", (2,)), ("pixels", (3, 40, 40))],
)
def test_maze_encodings(observation, shape):
    env = make_env(Settings(observation=observation))
    obs, _ = env.reset(seed=0)
    assert obs.shape == shape == env.observation_space.shape
    assert env.observation_space.contains(obs)
    if observation == "onehot":
        assert obs.sum() == 2 and obs[1] == 1 and obs[10 + 1] == 1  # row 1, col 1
    if observation == "onehot_joint":
        assert obs.argmax() == 11
    env.close()


def test_one_hot_states_matches_the_wrapper():
    env = make_env(Settings(game="catch"))
    obs, _ = env.reset(seed=3)
    state = env.unwrapped.symbolic_state()
    np.testing.assert_array_equal(one_hot_states(np.array([state]), np.array([10, 10, 10]))[0], obs)
    assert rounds_to_win(env) == 10


@pytest.mark.parametrize("game", ["maze", "catch", "wobble"])
def test_every_game_trains(game, fast):
    settings = Settings(game=game, max_episodes=2, seeds=(0, 1), bdqn=fast(learning_starts=20))
    result = train(settings)
    assert [r.n_episodes for r in result.runs] == [2, 2]
    assert all(r.env_steps > 0 for r in result.runs)


def test_pixel_observations_train(fast):
    settings = Settings(
        observation="pixels",
        max_episodes=1,
        max_episode_steps=40,
        seeds=(0,),
        bdqn=fast(learning_starts=10, buffer_size=200, target_update_period=20),
    )
    a = train(settings).runs[0]
    b = train(settings).runs[0]
    assert a.env_steps == 40
    assert a.steps == b.steps and a.returns == b.returns


def test_pixel_members_compact(fast):
    from rl.experiment import train_runs

    base = Settings(
        observation="pixels",
        max_episode_steps=30,
        bdqn=fast(learning_starts=10, buffer_size=200, target_update_period=20),
    )
    alone = train_runs([(base.replace(max_episodes=3), 2)])[0]
    mixed = train_runs([(base.replace(max_episodes=1), 1), (base.replace(max_episodes=3), 2)])
    assert mixed[1].steps == alone.steps and mixed[1].returns == alone.returns
