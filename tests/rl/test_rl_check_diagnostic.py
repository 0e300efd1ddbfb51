"""The mechanism diagnostic of the completion wait: why the greedy check fails, per cell."""

from __future__ import annotations

import numpy as np

from games.authors_maze import AuthorsMazeEnv
from rl.authors_bdqn import greedy_check_failures, wins_from_every_cell


def _oracle_policy(env):
    """A policy that wins from every cell: for each cell, the action whose next cell is one
    step closer to the target (breadth-first distances)."""
    target = env._target_cell
    dist = {target: 0}
    frontier = [target]
    cells = [*env.free_cells, target]
    while frontier:
        nxt = []
        for c in cells:
            if c in dist:
                continue
            for a in range(4):
                if env.next_cell(c, a) in frontier:
                    dist[c] = dist[frontier[0]] + 1
                    nxt.append(c)
                    break
        frontier = nxt
    policy = np.zeros(max(cells) + 1, dtype=int)
    for c in env.free_cells:
        policy[c] = min(range(4), key=lambda a: dist.get(env.next_cell(c, a), 10**6))
    return policy


def test_a_winning_policy_has_no_failing_cell_and_random_ones_agree_with_the_check():
    env = AuthorsMazeEnv()
    good = _oracle_policy(env)
    assert wins_from_every_cell(env, good)
    assert greedy_check_failures(env, good) == {
        "failing_cells": 0,
        "wall": 0,
        "two_cycle": 0,
        "longer_loop": 0,
    }
    rng = np.random.default_rng(0)
    for _ in range(200):
        policy = rng.integers(4, size=good.size)
        counts = greedy_check_failures(env, policy)
        assert (counts["failing_cells"] == 0) == wins_from_every_cell(env, policy)
        assert (
            counts["failing_cells"] == counts["wall"] + counts["two_cycle"] + counts["longer_loop"]
        )
        assert counts["failing_cells"] <= len(env.free_cells)


def test_failures_are_named_by_the_loop_they_end_in():
    env = AuthorsMazeEnv()
    good = _oracle_policy(env)
    start = env.free_cells[0]
    # Pushing into a wall: some action leaves the start cell where it is.
    stay = [a for a in range(4) if env.next_cell(start, a) == start]
    assert stay
    walls = good.copy()
    walls[start] = stay[0]
    counts = greedy_check_failures(env, walls)
    assert counts["wall"] >= 1 and counts["two_cycle"] == counts["longer_loop"] == 0
    # Back and forth between two neighbours.
    move = next(a for a in range(4) if env.next_cell(start, a) != start)
    other = env.next_cell(start, move)
    back = next(a for a in range(4) if env.next_cell(other, a) == start)
    cycle = good.copy()
    cycle[start], cycle[other] = move, back
    counts = greedy_check_failures(env, cycle)
    assert counts["two_cycle"] >= 1 and counts["wall"] == 0


def test_a_run_records_the_diagnostic_of_every_check_it_runs():
    from rl.experiment import train
    from rl.settings import Settings

    # A 1-episode streak: the check runs after every won episode.
    s = Settings(protocol="authors", success_window=1, max_episodes=6, seeds=(0,))
    run = train(s).runs[0]
    diag = run.info.get("check_diagnostic", [])
    wins = [e for e, won in enumerate(run.successes, start=1) if won]
    assert wins and [d["episode"] for d in diag] == wins
    for d in diag:
        assert 0 <= d["failing_cells"] <= 35 and d["shaping_mean"] == 0.0  # no feedback
        assert d["beta"] > 0
