"""MCTS trajectory generation as in the paper's "Trajectory Generation" section."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import games
from games.maze import MazeEnv
from games.mcts import MCTSSettings, _Node, _Tree, generate_trajectories, state_coverage


@pytest.fixture(scope="module")
def maze_runs():
    """K=20 on the paper's maze for a few seeds (each run well under a second)."""
    return {
        seed: generate_trajectories(MCTSSettings(game="maze", k=20, seed=seed)) for seed in range(4)
    }


def state_actions(trajectories):
    return {(sap.state, sap.action) for trajectory in trajectories for sap in trajectory}


def test_defaults_follow_the_paper():
    settings = MCTSSettings()
    assert (settings.c, settings.k, settings.only_wins, settings.backup) == (0.5, 10, True, "mean")
    assert settings.max_steps == games.MAX_EPISODE_STEPS["maze"]


def test_same_seed_same_trajectories():
    settings = MCTSSettings(game="maze", k=5, seed=0)
    assert (
        generate_trajectories(settings).trajectories == generate_trajectories(settings).trajectories
    )
    other = generate_trajectories(dataclasses.replace(settings, seed=1))
    assert other.trajectories != generate_trajectories(settings).trajectories


def test_first_k_are_a_prefix_of_the_first_2k(maze_runs):
    ten = generate_trajectories(MCTSSettings(game="maze", k=10, seed=0))
    assert ten.trajectories == maze_runs[0].trajectories[:10]


def test_every_maze_trajectory_is_a_complete_game_from_start_to_target(maze_runs):
    for result in maze_runs.values():
        assert len(result.trajectories) == 20 and result.n_won >= 20
        for index, trajectory in enumerate(result.trajectories):
            assert trajectory[0].state == (1, 1)
            assert trajectory[-1].next_state == (8, 8)
            assert all(sap.next_state != (8, 8) for sap in trajectory[:-1])
            assert [sap.step for sap in trajectory] == list(range(len(trajectory)))
            assert {sap.episode for sap in trajectory} == {index}
            for before, after in zip(trajectory, trajectory[1:], strict=False):
                assert after.state == before.next_state
            assert len(trajectory) <= 200


def test_outcomes_are_the_oracle_judgements(maze_runs):
    env = games.make("maze")
    env.reset(seed=0)
    for trajectory in maze_runs[0].trajectories:
        for sap in trajectory:
            env.unwrapped.set_state(sap.state)
            assert sap.outcome == env.unwrapped.classify(sap.action)
    env.close()


def test_later_trajectories_get_closer_to_the_shortest_path(maze_runs):
    # Exploitation: once the target has been found, UCB follows the better values.
    for result in maze_runs.values():
        lengths = [len(trajectory) for trajectory in result.trajectories]
        assert sum(lengths[-5:]) / 5 < sum(lengths[:5]) / 5
        assert min(lengths) >= 30  # never shorter than the BFS shortest path


def test_coverage_grows_with_k_on_the_maze(maze_runs):
    # The first winning trajectory already wanders through most of the 38 free cells, so
    # distinct *states* can only grow a little (and for some seeds not at all); distinct
    # state-action pairs, what ErrP labels are attached to, grow for every seed.
    state_gain = 0
    for result in maze_runs.values():
        states = [len(state_coverage(result.trajectories[:k])) for k in (1, 10, 20)]
        pairs = [len(state_actions(result.trajectories[:k])) for k in (1, 10, 20)]
        assert states[0] <= states[1] <= states[2] <= 38
        assert pairs[0] < pairs[1] <= pairs[2]
        state_gain += states[1] - states[0]
    assert state_gain > 0


@pytest.mark.parametrize("game", ["wobble", "catch"])
def test_other_games_win_rounds_and_cover_more_states_with_k(game):
    result = generate_trajectories(MCTSSettings(game=game, k=20, seed=0))
    for trajectory in result.trajectories:
        last = trajectory[-1]
        if game == "wobble":  # the cursor stepped onto the target
            cursor, target = last.state
            assert cursor + (1 if last.action == 1 else -1) == target
        else:  # the egg landed in the cart
            egg_row, egg_col, cart = last.state
            assert egg_row == 8 and egg_col == min(max(cart + (0, -1, 1)[last.action], 0), 9)
            assert len(trajectory) == 9
    coverage = [len(state_coverage(result.trajectories[:k])) for k in (1, 10, 20)]
    assert coverage[0] < coverage[1] < coverage[2]


def test_only_wins_false_returns_the_first_k_whatever_their_result():
    result = generate_trajectories(MCTSSettings(game="catch", k=30, only_wins=False, seed=1))
    assert result.n_attempted == 30 and len(result.trajectories) == 30
    assert result.n_won < 30  # some early eggs are missed while the tree is empty


def _tree_after(pairs, n_actions=2):
    """A tree whose counts are those of one trajectory through ``pairs``."""
    tree = _Tree(n_actions, 0.5, np.random.default_rng(0))
    for state, action in pairs:
        node = tree.nodes.setdefault(state, _Node(n_actions))
        node.n[action] += 1
        node.n_total += 1
    return tree


def test_backup_mean_is_the_mean_discounted_return_of_every_visit():
    pairs = [((0,), 0), ((1,), 1), ((0,), 0), ((2,), 0)]  # (0,) taken twice
    tree = _tree_after(pairs)
    tree.backup(pairs, 1.0, 0.5, "mean")
    # Returns along the trajectory: G_3 = 1, G_2 = 0.5, G_1 = 0.25, G_0 = 0.125.
    assert tree.nodes[(2,)].q[0] == 1.0
    assert tree.nodes[(1,)].q[1] == 0.25
    assert tree.nodes[(0,)].q[0] == pytest.approx((0.5 + 0.125) / 2)
    # A lost trajectory through (2,) halves its mean.
    tree.nodes[(2,)].n[0] += 1
    tree.backup([((2,), 0)], 0.0, 0.5, "mean")
    assert tree.nodes[(2,)].q[0] == 0.5


def test_backup_overwrite_is_the_literal_sweep_from_the_end():
    pairs = [((0,), 0), ((1,), 1), ((0,), 0), ((2,), 0)]
    tree = _tree_after(pairs)
    tree.backup(pairs, 1.0, 0.5, "overwrite")
    # Q(s_t, a_t) := r + gamma * Q(s_{t+1}, a_{t+1}), swept t = 3, 2, 1, 0.
    assert tree.nodes[(2,)].q[0] == 1.0
    assert tree.nodes[(1,)].q[1] == 0.25
    assert tree.nodes[(0,)].q[0] == 0.125  # the earliest visit is written last


def test_ucb_tries_untried_actions_first_then_maximises_q_plus_bonus():
    tree = _Tree(3, 0.5, np.random.default_rng(0))
    first_three = [tree.select((0,)) for _ in range(3)]
    assert sorted(first_three) == [0, 1, 2]
    node = tree.nodes[(0,)]
    node.q = [0.0, 1.0, 0.0]
    assert tree.select((0,)) == 1  # equal bonuses: the best Q wins
    assert node.n == [1, 2, 1] and node.n_total == 4
    # With equal Q the least tried action has the largest bonus c*sqrt(log N(s) / N(s,a)).
    node.q = [0.0, 0.0, 0.0]
    node.n, node.n_total = [3, 1, 3], 7
    assert tree.select((0,)) == 1


def test_overwrite_backup_also_generates_winning_trajectories():
    result = generate_trajectories(MCTSSettings(game="wobble", k=5, backup="overwrite"))
    assert len(result.trajectories) == 5


def test_a_too_small_budget_is_an_error_not_a_short_list():
    env = MazeEnv(layout=["1111111111"], start=(0, 0), target=(0, 9))
    with pytest.raises(RuntimeError, match="found 0 of 1"):
        generate_trajectories(MCTSSettings(game="maze", k=1, max_steps=5, max_trajectories=3), env)


def test_custom_env_and_result_to_json():
    env = MazeEnv(layout=["111", "101", "111"], start=(0, 0), target=(2, 2))
    result = generate_trajectories(MCTSSettings(game="maze", k=3, max_steps=20), env)
    assert all(trajectory[-1].next_state == (2, 2) for trajectory in result.trajectories)
    data = json.loads(json.dumps(result.to_dict()))
    assert data["settings"]["k"] == 3 and len(data["trajectories"]) == 3


@pytest.mark.parametrize(
    "bad",
    [{"game": "pong"}, {"k": 0}, {"c": -1.0}, {"gamma": 1.5}, {"backup": "max"}, {"max_steps": 0}],
)
def test_settings_are_validated(bad):
    with pytest.raises(ValueError):
        MCTSSettings(**bad)
