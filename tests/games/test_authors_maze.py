"""The authors' testbed: rule for rule what their ``Qmaze`` (``rl_errp.py``) does.

The expected values below were transcribed from running their class on the walk this test
plays (their code is not in this repository): the start cell of each episode, a seeded
uniformly random action sequence of 600 steps, and per step their reward, game status and the
agent's cell in the observation.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import games  # noqa: F401  (registers the envs)
from games.authors_maze import AUTHORS_LAYOUT, AUTHORS_TARGET, AuthorsMazeEnv

THEIR_MAZE = [
    "10111110",
    "11100100",
    "00011100",
    "11110001",
    "10001111",
    "10111001",
    "11101101",
    "00000001",
]
"""The ``maze`` array of their script, row by row (1 free, 0 wall)."""

THEIR_OPTIMAL_ACTION = {
    (0, 0): 3,
    (0, 2): 1,
    (0, 3): 1,
    (0, 4): 1,
    (0, 5): 3,
    (0, 6): 2,
    (1, 0): 1,
    (1, 1): 1,
    (1, 2): 0,
    (1, 5): 3,
    (2, 3): 3,
    (2, 4): 2,
    (2, 5): 2,
    (3, 0): 3,
    (3, 1): 2,
    (3, 2): 2,
    (3, 3): 2,
    (3, 7): 3,
    (4, 0): 3,
    (4, 4): 1,
    (4, 5): 1,
    (4, 6): 1,
    (4, 7): 3,
    (5, 0): 3,
    (5, 2): 1,
    (5, 3): 1,
    (5, 4): 0,
    (5, 7): 3,
    (6, 0): 1,
    (6, 1): 1,
    (6, 2): 0,
    (6, 4): 0,
    (6, 5): 2,
    (6, 7): 3,
}
"""Their ``opt_maze`` entries for the free cells (0 up, 1 right, 2 left, 3 down)."""

WALK_SEED = 2024
"""``np.random.default_rng(2024)``: first the start cell of episode 1, then 600 actions,
then one more start cell each time an episode ends."""
WALK_STARTS = [(1, 2), (4, 6), (4, 0), (6, 2), (3, 3)]
WALK_REWARDS = (
    "mrrrrrrrrmrrrrrrrrrmrrrrrrrmmrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrmrmmrrrrrrrrrrrrrrrrrrrrmmmr"
    "rrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrmrrrrmmrrrrrrrrrrrrmrrrrmrrrrrrrrrr"
    "rrrrrrrrrrrmmmmrrrrrrmmrrrrrrrrrrrrrrrmmrrrrrrrrrrrrrrrrrrrrrrrrrrmrrrrrrrrrrrrrrrrrrrrr"
    "rrrrrrrrrrrrrrmmrrrrrrrrrrrmrrrmrrrmmrrrmrrrrrrrrrrrrrrrrrrrrrrrrrrrrrmmrrrrrrrrrrrrrrrr"
    "rrrrrrmrrrrmrrrrrrrrrrrrrrrrrrrmrrrrrmrrrrrrrrrrrrrrrrrrrrrrrrrrrrrmmmrrrrrrrrrrrrrrrrrr"
    "rmrrrrrrrrrrrrrrrrrrrrmmmrmrrrrrrrrrrmrrrrrrrrmrrrrrrrrrmrrmmmrrmrrrrrrrrrrrrWmmrmrrrrrr"
    "rrrrmrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrmrrrrrrrrrrrrrrrrrrrrrr"
)
"""Their reward per step: m = -0.04 (move), r = -0.25 (revisit or bump), W = +1 (win)."""
WALK_STATUS = (
    "........................................................................................"
    ".................................................L......................................"
    "........................................................................................"
    ".............L.........................................................................."
    "................................................................L......................."
    ".............................................................................W.........."
    "........................................................................"
)
"""Their ``game_status()`` after each step: . not over, L lose, W win."""
WALK_CELLS = (
    "9 9 9 10 10 10 10 10 10 2 2 10 2 2 2 10 10 10 2 3 2 10 9 9 9 10 9 8 0 0 0 0 8 8 8 8 "
    "8 9 10 2 2 10 10 10 10 9 9 9 9 10 10 10 10 10 10 2 3 3 3 3 4 4 5 6 6 5 6 6 6 6 6 6 "
    "6 6 6 6 6 6 6 6 6 5 5 5 13 21 20 20 21 13 21 13 13 13 13 5 5 5 5 5 4 3 4 3 4 4 5 4 "
    "5 4 3 3 4 4 5 4 4 4 3 4 3 2 3 2 3 3 3 2 2 3 4 3 2 2 2 2 2 2 38 38 38 37 37 37 38 38 "
    "39 31 39 39 31 31 31 31 31 31 31 31 31 39 47 47 47 47 47 55 55 47 47 39 39 39 31 31 "
    "31 31 31 31 31 31 31 31 31 39 38 37 37 36 44 52 53 53 53 53 52 52 44 43 42 42 42 42 "
    "43 42 42 43 44 43 42 43 42 43 43 42 50 49 49 50 50 50 42 50 50 42 50 42 42 43 43 42 "
    "42 43 42 50 50 50 49 49 49 50 49 49 48 48 48 49 49 49 49 48 48 48 48 49 49 48 49 50 "
    "50 42 42 43 42 43 43 44 36 36 37 36 37 37 36 44 52 52 44 52 24 25 25 25 25 24 24 32 "
    "24 25 25 24 32 40 32 32 40 48 40 48 48 49 50 50 50 50 42 42 42 42 50 50 50 50 50 49 "
    "48 48 48 48 48 48 48 49 49 49 49 49 49 50 50 50 42 42 42 42 43 44 43 43 42 42 42 42 "
    "42 42 50 49 49 50 50 42 42 42 50 42 43 42 43 44 36 44 43 44 36 37 37 37 37 36 36 37 "
    "36 36 36 36 36 44 36 44 44 43 43 43 44 52 52 52 52 52 52 53 53 53 53 53 53 52 44 36 "
    "36 37 36 36 44 36 36 36 36 36 44 44 44 44 52 52 44 52 44 50 50 49 48 40 48 49 50 49 "
    "49 50 49 48 48 49 49 49 48 40 40 40 48 40 40 32 32 40 40 48 49 50 49 50 50 50 49 49 "
    "48 49 48 40 48 49 49 50 42 43 44 44 52 52 52 52 44 43 44 52 52 52 44 36 36 44 52 52 "
    "52 44 44 36 37 36 36 44 36 36 36 37 37 37 38 38 38 39 47 55 47 39 31 39 39 31 39 31 "
    "31 31 31 39 47 47 55 63 26 25 25 24 24 25 25 26 25 26 25 26 25 24 32 32 32 32 32 32 "
    "32 24 24 24 25 25 26 25 25 25 25 25 24 24 24 25 26 26 25 24 24 24 25 25 24 24 25 24 "
    "25 24 24 24 24 25 25 26 26 26 27 19 27 27 27 27 27 26 25 25 26 27 27 27 26 26 26 25 "
    "24 24 25 25 25 25 "
)
"""The agent's cell (row * 8 + col) in their observation after each step."""
REWARD_OF = {"m": -0.04, "r": -0.25, "W": 1.0}


def test_layout_and_target_are_theirs():
    assert list(AUTHORS_LAYOUT) == THEIR_MAZE
    assert AUTHORS_TARGET == (7, 7)


def test_the_oracle_is_their_optimal_action_table():
    env = AuthorsMazeEnv(observation="cell")
    env.reset(seed=0)
    for cell, action in THEIR_OPTIMAL_ACTION.items():
        env.unwrapped.set_state(cell)
        assert env.correct_actions() == frozenset({action}), cell
        assert env.classify(action) == "correct"


def test_random_walk_matches_their_qmaze_step_for_step():
    env = AuthorsMazeEnv()
    rng = np.random.default_rng(WALK_SEED)
    free = [(r, c) for r in range(8) for c in range(8) if THEIR_MAZE[r][c] == "1"]
    free.remove((7, 7))
    starts = [free[int(rng.integers(len(free)))]]
    obs, _ = env.reset(seed=0, options={"start": starts[0]})
    actions = rng.integers(4, size=600)
    rewards, status, cells = "", "", []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(int(action))
        assert not truncated
        rewards += {-0.04: "m", -0.25: "r", 1.0: "W"}[round(reward, 2)]
        status += "W" if info["won"] else "L" if info["lost"] else "."
        assert terminated == (info["won"] or info["lost"])
        assert obs.dtype == np.float32 and obs.shape == (64,)
        assert sorted(set(obs.tolist())) == [0.0, 0.5, 1.0] and (obs == 0.5).sum() == 1
        assert np.array_equal(obs == 0.0, np.array([ch == "0" for row in THEIR_MAZE for ch in row]))
        cells.append(int(np.flatnonzero(obs == 0.5)[0]))
        if terminated:
            starts.append(free[int(rng.integers(len(free)))])
            obs, _ = env.reset(options={"start": starts[-1]})
    assert starts == WALK_STARTS
    assert rewards == WALK_REWARDS
    assert status == WALK_STATUS
    assert cells == [int(c) for c in WALK_CELLS.split()]


def test_an_episode_is_lost_below_minus_32():
    env = AuthorsMazeEnv(start=(0, 0))
    env.reset(seed=1)
    total, steps = 0.0, 0
    while True:
        _, reward, terminated, _, info = env.step(0)  # up from (0, 0): a bump every step
        total += reward
        steps += 1
        if terminated:
            break
    assert info["lost"] and not info["won"]
    assert total < -32 <= total - reward
    assert steps == 129  # -0.25 a bump: -32.25 < -32 at the 129th


def test_random_start_is_uniform_over_free_cells_but_the_target():
    env = gym.make("errp/AuthorsMaze-v0", observation="cell")
    env.reset(seed=3)
    seen = {tuple(env.reset()[0]) for _ in range(2000)}
    assert AUTHORS_TARGET not in seen
    assert seen == set(THEIR_OPTIMAL_ACTION)


def test_same_seed_same_episodes():
    def play(seed):
        env = AuthorsMazeEnv()
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(300):
            obs, reward, terminated, _, _ = env.step(int(rng.integers(4)))
            out.append((int(np.argmin(np.abs(obs - 0.5))), reward))
            if terminated:
                env.reset()
        return out

    assert play(5) == play(5)
    assert play(5) != play(6)


def test_unknown_observation_mode_is_refused():
    with pytest.raises(ValueError, match="observation"):
        AuthorsMazeEnv(observation="pixels")
