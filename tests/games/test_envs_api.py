"""Every game is a well-behaved Gymnasium env: registered ids, check_env, determinism, render."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import AddRenderObservation

import games
from games.oracle import GridGameEnv


def test_importing_games_registers_every_id():
    assert games.ENV_IDS == {
        "wobble": "errp/Wobble-v0",
        "catch": "errp/Catch-v0",
        "maze": "errp/Maze-v0",
    }
    for env_id in games.ENV_IDS.values():
        assert env_id in gym.registry


def test_time_limits_come_from_the_registration():
    assert gym.spec("errp/Maze-v0").max_episode_steps == 200
    assert gym.spec("errp/Wobble-v0").max_episode_steps == 200
    # Catch episodes have a fixed length (10 eggs x 9 steps): no TimeLimit.
    assert gym.spec("errp/Catch-v0").max_episode_steps is None


def test_unknown_game_name_is_rejected():
    with pytest.raises(ValueError, match="unknown game"):
        games.env_id("pong")


@pytest.mark.parametrize("render_mode", [None, "rgb_array", "ansi"])
def test_check_env_passes_without_any_warning(game, make_env, render_mode):
    env = make_env(game, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # Gymnasium's checker reports problems as warnings
        check_env(env.unwrapped)


def test_each_env_names_its_game_and_uses_the_oracle_base(game, make_env):
    env = make_env(game)
    assert isinstance(env.unwrapped, GridGameEnv)
    assert env.unwrapped.game == game
    assert len(env.unwrapped.action_names) == env.action_space.n


def _rollout(env: gym.Env, seed: int, n_steps: int) -> list:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    trace = []
    for _ in range(n_steps):
        action = int(env.action_space.sample())
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((action, tuple(obs), reward, terminated, truncated, info["won"]))
        if terminated or truncated:
            obs, _ = env.reset()
            trace.append(("reset", tuple(obs)))
    return trace


def test_same_seed_gives_the_same_episodes(game, make_env):
    first = _rollout(make_env(game), seed=7, n_steps=400)
    second = _rollout(make_env(game), seed=7, n_steps=400)
    assert first == second


def test_different_seeds_give_different_starts_where_the_game_is_random(make_env):
    for name in ("wobble", "catch"):
        env = make_env(name)
        starts = {tuple(env.reset(seed=seed)[0]) for seed in range(30)}
        assert len(starts) > 1, name


def test_observations_are_fresh_arrays_in_the_space(game, make_env):
    env = make_env(game)
    obs, _ = env.reset(seed=0)
    seen = [obs]
    for _ in range(30):
        obs, *_ = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert obs.dtype == np.int64
        assert all(obs is not other for other in seen)
        seen.append(obs)
    snapshot = [tuple(o) for o in seen]
    seen[0][:] = 0  # a caller scribbling on an old observation must not change the env
    obs, *_ = env.step(0)
    assert [tuple(o) for o in seen[1:]] == snapshot[1:]


def test_invalid_actions_are_refused(game, make_env):
    env = make_env(game)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.unwrapped.step(env.action_space.n)
    with pytest.raises(ValueError):
        env.unwrapped.classify(-1)


def test_rgb_array_is_a_uint8_frame_that_follows_the_agent(game, make_env):
    env = make_env(game, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    cell = env.unwrapped.cell_px
    assert frame.shape[0] % cell == 0 and frame.shape[1] % cell == 0
    # Step with a correct (moving) action: the picture must change.
    env.step(min(env.unwrapped.correct_actions()))
    assert not np.array_equal(env.render(), frame)


def test_rgb_frame_works_as_an_image_observation(game, make_env):
    env = AddRenderObservation(make_env(game, render_mode="rgb_array"), render_only=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == env.observation_space.shape
    assert obs in env.observation_space
    obs, *_ = env.step(0)
    assert np.array_equal(obs, env.render())


def test_ansi_is_a_text_grid(game, make_env):
    env = make_env(game, render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    lines = text.rstrip("\n").split("\n")
    assert len({len(line) for line in lines}) == 1
    assert {"maze": (10, 10), "catch": (10, 10), "wobble": (1, 20)}[game] == (
        len(lines),
        len(lines[0]),
    )


def test_render_without_mode_warns_and_returns_none(make_env):
    env = make_env("maze")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.unwrapped.render() is None


def test_get_state_set_state_round_trip(game, make_env):
    env = make_env(game)
    env.reset(seed=1)
    for _ in range(5):
        env.step(env.action_space.sample())
    saved = env.unwrapped.get_state()
    symbolic = env.unwrapped.symbolic_state()
    assert saved[: len(symbolic)] == symbolic
    for _ in range(5):
        env.step(env.action_space.sample())
    env.unwrapped.set_state(saved)
    assert env.unwrapped.get_state() == saved
    env.unwrapped.set_state(symbolic)  # an observation (e.g. SAP.state) is accepted too
    assert env.unwrapped.symbolic_state() == symbolic
    with pytest.raises(ValueError):
        env.unwrapped.set_state((0,))


def test_classify_and_correct_actions_leave_the_state_alone(game, make_env):
    env = make_env(game)
    env.reset(seed=2)
    before = env.unwrapped.get_state()
    for action in range(env.action_space.n):
        env.unwrapped.classify(action)
    env.unwrapped.correct_actions()
    assert env.unwrapped.get_state() == before


def test_following_the_oracle_earns_the_reward_threshold(game, make_env):
    env = make_env(game)
    env.reset(seed=4)
    total, done = 0.0, False
    while not done:
        action = min(env.unwrapped.correct_actions())
        _, reward, terminated, truncated, _ = env.step(action)
        total += reward
        done = terminated or truncated
    assert terminated and not truncated
    assert total == env.spec.reward_threshold
