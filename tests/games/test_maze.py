"""Maze: the paper's layout, moves and wall bumps, sparse reward, BFS oracle."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from games.maze import DOWN, LAYOUT, LEFT, RIGHT, UP, MazeEnv

DESIGN_LAYOUT = [
    "0000000000",
    "0101111100",
    "0111001000",
    "0000111000",
    "0111100010",
    "0100011110",
    "0101110010",
    "0111011010",
    "0011100010",
    "0000000000",
]


def free_cells():
    return [(r, c) for r in range(10) for c in range(10) if DESIGN_LAYOUT[r][c] == "1"]


def reference_distances(target=(8, 8)):
    """An independent BFS over DESIGN.md's layout, to check the env's oracle against."""
    distance = {target: 0}
    queue = deque([target])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nxt = (r + dr, c + dc)
            if DESIGN_LAYOUT[nxt[0]][nxt[1]] == "1" and nxt not in distance:
                distance[nxt] = distance[(r, c)] + 1
                queue.append(nxt)
    return distance


@pytest.fixture
def maze(make_env):
    env = make_env("maze")
    env.reset(seed=0)
    return env


def test_layout_start_and_target_are_those_of_the_original_experiments(maze):
    assert list(LAYOUT) == DESIGN_LAYOUT
    obs, _ = maze.reset()
    assert tuple(obs) == (1, 1)
    assert maze.unwrapped.target == (8, 8)


def test_actions_are_up_right_left_down_in_the_authors_order(maze):
    assert maze.unwrapped.action_names == ("up", "right", "left", "down")
    moves = {}
    for action in (UP, RIGHT, LEFT, DOWN):
        maze.unwrapped.set_state((2, 2))
        obs, *_ = maze.step(action)
        moves[action] = tuple(obs)
    # (2, 2): up (1, 2) is a wall, right (2, 3) free, left (2, 1) free, down (3, 2) wall.
    assert moves == {UP: (2, 2), RIGHT: (2, 3), LEFT: (2, 1), DOWN: (2, 2)}


def test_wall_bump_keeps_position_and_sets_bumped(maze):
    obs, reward, terminated, truncated, info = maze.step(UP)  # (0, 1) is a wall
    assert tuple(obs) == (1, 1)
    assert info["bumped"] is True
    assert (reward, terminated, truncated) == (0.0, False, False)
    assert maze.unwrapped.bumped
    obs, _, _, _, info = maze.step(DOWN)
    assert tuple(obs) == (2, 1) and info["bumped"] is False


def test_bump_blinks_the_agent_in_the_next_frame(make_env):
    env = make_env("maze", render_mode="rgb_array")
    env.reset(seed=0)
    normal = env.render()
    env.step(UP)  # bump: same cell, different colour
    blinked = env.render()
    assert not np.array_equal(normal, blinked)
    env.step(DOWN)
    env.step(UP)  # back to (1, 1) by a real move: normal colour again
    assert np.array_equal(env.render(), normal)


def test_reward_is_sparse_win_only(maze):
    rewards = []
    for _ in range(30):
        action = min(maze.unwrapped.correct_actions())
        _, reward, terminated, _, info = maze.step(action)
        rewards.append(reward)
    assert rewards[:-1] == [0.0] * 29
    assert rewards[-1] == 1.0 and terminated
    assert info["round_over"] and info["won"]


def test_losing_is_the_registered_step_limit(maze):
    for step in range(1, 201):
        _, reward, terminated, truncated, _ = maze.step(UP if step % 2 else DOWN)
        assert reward == 0.0 and not terminated
        assert truncated == (step == 200)


def test_shaped_variant_is_an_option_and_off_by_default(make_env):
    assert make_env("maze").unwrapped.shaped is False
    env = make_env("maze", shaped=True)
    env.reset(seed=0)
    assert env.step(UP)[1] == pytest.approx(-0.1)  # bump
    assert env.step(DOWN)[1] == pytest.approx(-0.01)  # ordinary step
    env.unwrapped.set_state((7, 8))
    assert env.step(DOWN)[1] == 1.0  # the win is still +1


def test_correct_actions_are_exactly_the_shortest_path_moves_everywhere(maze):
    distance = reference_distances()
    moves = {UP: (-1, 0), RIGHT: (0, 1), LEFT: (0, -1), DOWN: (1, 0)}
    assert distance[(1, 1)] == 30
    for cell in free_cells():
        maze.unwrapped.set_state(cell)
        expected = {
            action
            for action, (dr, dc) in moves.items()
            if distance.get((cell[0] + dr, cell[1] + dc)) == distance[cell] - 1
        }
        assert maze.unwrapped.correct_actions() == frozenset(expected), cell
    assert maze.unwrapped.shortest_path_length() in distance.values()


def test_classify_wall_bump_is_omission_and_wrong_move_commission(maze):
    unwrapped = maze.unwrapped
    assert unwrapped.correct_actions() == {DOWN}  # at the start only down leads anywhere
    assert unwrapped.classify(DOWN) == "correct"
    assert {unwrapped.classify(a) for a in (UP, RIGHT, LEFT)} == {"omission"}
    unwrapped.set_state((2, 2))  # on the path: (2,1) -> (2,2) -> (2,3)
    assert unwrapped.correct_actions() == {RIGHT}
    assert unwrapped.classify(LEFT) == "commission"  # moves back: a wrong cell
    assert unwrapped.classify(UP) == "omission"  # wall
    assert unwrapped.correct_actions() is unwrapped.correct_actions()  # cached table


def test_a_loop_in_the_maze_gives_two_shortest_ways_from_one_cell(maze):
    # (8, 2) sits on a loop: up via (7, 2) and right via (8, 3) are equally short. Every other
    # cell but the target has exactly one correct action; on the target there is none.
    counts = {}
    for cell in free_cells():
        maze.unwrapped.set_state(cell)
        counts[cell] = maze.unwrapped.correct_actions()
    assert counts.pop((8, 2)) == {UP, RIGHT}
    assert counts.pop((8, 8)) == frozenset()
    assert all(len(actions) == 1 for actions in counts.values())


def test_set_state_refuses_walls(maze):
    with pytest.raises(ValueError, match="free cell"):
        maze.unwrapped.set_state((0, 0))


def test_custom_layout_is_validated():
    with pytest.raises(ValueError, match="not reachable"):
        MazeEnv(layout=["111", "000", "111"], start=(0, 0), target=(2, 2))
    with pytest.raises(ValueError, match="free cell"):
        MazeEnv(layout=["111", "101", "111"], start=(1, 1), target=(2, 2))
    env = MazeEnv(layout=["11", "11"], start=(0, 0), target=(1, 1))
    env.reset(seed=0)
    assert env.correct_actions() == {RIGHT, DOWN}
    assert env.classify(UP) == "omission"  # the grid edge counts as a wall


def test_ansi_shows_walls_agent_and_target(make_env):
    env = make_env("maze", render_mode="ansi")
    env.reset(seed=0)
    lines = env.render().splitlines()
    assert lines[0] == "#" * 10
    assert lines[1][1] == "A" and lines[8][8] == "+"
    env.step(UP)
    assert env.render().splitlines()[1][1] == "*"  # blink after a bump
