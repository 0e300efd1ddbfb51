"""The scripted observed agent of the recording protocol, and the SAP sessions it produces."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

import games
from games.observed_agent import ObservedAgent, iter_observation, observation_session
from games.sap import SAP


def test_error_rate_matches_p_err_within_a_four_sigma_bound(game):
    n, p_err = 3000, 0.2
    saps = observation_session(game, n_actions=n, p_err=p_err, seed=11)
    errors = sum(sap.is_error for sap in saps)
    bound = 4 * math.sqrt(n * p_err * (1 - p_err))  # binomial sd; fails about 1 run in 16000
    assert abs(errors - n * p_err) < bound


@pytest.mark.parametrize("p_err, expected", [(0.0, {"correct"}), (1.0, {"commission", "omission"})])
def test_extreme_error_rates_give_only_correct_or_only_wrong_actions(game, p_err, expected):
    saps = observation_session(game, n_actions=300, p_err=p_err, seed=0)
    outcomes = {sap.outcome for sap in saps}
    assert outcomes <= expected and outcomes


def test_wrong_actions_are_uniform_among_the_wrong_ones(make_env):
    # At the maze start only DOWN is correct: the three wrong actions should be equally likely.
    env = make_env("maze")
    env.reset(seed=0)
    agent = ObservedAgent(p_err=1.0, rng=np.random.default_rng(5))
    counts = Counter(agent.act(env) for _ in range(3000))
    assert set(counts) == {0, 1, 2}
    for action in (0, 1, 2):
        assert abs(counts[action] - 1000) < 4 * math.sqrt(3000 * (1 / 3) * (2 / 3))


def test_correct_actions_are_uniform_among_the_correct_ones(make_env):
    env = make_env("maze")
    env.reset(seed=0)
    env.unwrapped.set_state((8, 2))  # two shortest ways: up and right
    agent = ObservedAgent(p_err=0.0, rng=np.random.default_rng(6))
    counts = Counter(agent.act(env) for _ in range(2000))
    assert set(counts) == {0, 1}
    assert abs(counts[0] - 1000) < 4 * math.sqrt(2000 * 0.25)


def test_act_does_not_change_the_env(make_env):
    env = make_env("catch")
    env.reset(seed=0)
    before = env.unwrapped.get_state()
    ObservedAgent(rng=np.random.default_rng(0)).act(env)
    assert env.unwrapped.get_state() == before


def test_p_err_outside_zero_one_is_rejected():
    with pytest.raises(ValueError):
        ObservedAgent(p_err=1.5)


def test_onsets_follow_the_pause_and_the_interval():
    saps = observation_session("wobble", n_actions=5, interval=1.5, pause=10.0, seed=0)
    assert [sap.onset for sap in saps] == [10.0, 11.5, 13.0, 14.5, 16.0]
    assert observation_session("wobble", n_actions=0, seed=0) == []


def test_session_records_states_actions_and_the_oracle_outcome(game):
    saps = observation_session(game, n_actions=250, seed=3)
    assert all(isinstance(sap, SAP) and sap.game == game for sap in saps)
    env = games.make(game)
    env.reset(seed=0)
    for sap in saps:
        env.unwrapped.set_state(sap.state)
        assert env.unwrapped.classify(sap.action) == sap.outcome
    for before, after in zip(saps, saps[1:], strict=False):
        if after.episode == before.episode:
            assert after.step == before.step + 1
            assert after.state == before.next_state
        else:
            assert (after.episode, after.step) == (before.episode + 1, 0)
    env.close()


def test_episodes_increment_when_an_episode_ends():
    # Catch episodes last exactly 90 steps.
    saps = observation_session("catch", n_actions=200, seed=0)
    assert [sap.episode for sap in saps] == [0] * 90 + [1] * 90 + [2] * 20
    assert saps[90].step == 0 and saps[90].state[0] == 0


def test_same_seed_same_session_and_other_seed_another(game):
    first = observation_session(game, n_actions=120, seed=42)
    assert first == observation_session(game, n_actions=120, seed=42)
    assert first != observation_session(game, n_actions=120, seed=43)


def test_iter_observation_plays_live_in_a_given_env(make_env):
    env = make_env("maze", render_mode="rgb_array")
    stream = iter_observation("maze", seed=1, env=env)
    sap, yielded = next(stream)
    assert yielded is env
    assert sap.onset is None and sap.step == 0 and sap.state == (1, 1)
    assert env.unwrapped.symbolic_state() == sap.next_state  # env shown after the action
    assert env.render().shape == (160, 160, 3)
    with pytest.raises(ValueError, match="plays"):
        next(iter_observation("wobble", env=env))
