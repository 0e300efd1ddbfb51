"""Wobble: a cursor on 20 cells, a target 1-3 cells away, a new target each time it is reached."""

from __future__ import annotations

import pytest

from games.wobble import LEFT, RIGHT


@pytest.fixture
def wobble(make_env):
    env = make_env("wobble")
    env.reset(seed=0)
    return env


def test_cursor_starts_in_the_centre_and_the_target_1_to_3_cells_away(make_env):
    env = make_env("wobble")
    offsets = set()
    for seed in range(80):
        cursor, target = env.reset(seed=seed)[0]
        assert cursor == 10
        offsets.add(int(target - cursor))
    assert offsets == {-3, -2, -1, 1, 2, 3}


def test_cursor_moves_one_cell_and_bumps_at_the_edges(wobble):
    wobble.unwrapped.set_state((5, 8))
    assert wobble.step(RIGHT)[0][0] == 6
    assert wobble.step(LEFT)[0][0] == 5
    wobble.unwrapped.set_state((0, 2))
    obs, _, _, _, info = wobble.step(LEFT)
    assert obs[0] == 0 and info["bumped"]
    wobble.unwrapped.set_state((19, 17))
    obs, _, _, _, info = wobble.step(RIGHT)
    assert obs[0] == 19 and info["bumped"]


def test_reaching_the_target_scores_and_a_new_target_appears_with_the_cursor_in_place(wobble):
    for _ in range(200):
        cursor, target = wobble.unwrapped.symbolic_state()
        wobble.unwrapped.set_state((cursor, cursor + 1 if cursor < 19 else cursor - 1, 0))
        action = RIGHT if cursor < 19 else LEFT
        obs, reward, terminated, _, info = wobble.step(action)
        new_cursor, new_target = (int(v) for v in obs)
        assert reward == 1.0 and info["won"] and info["round_over"] and not terminated
        assert 1 <= abs(new_target - new_cursor) <= 3
        assert 0 <= new_target < 20


def test_not_reaching_the_target_scores_nothing(wobble):
    wobble.unwrapped.set_state((5, 8))
    _, reward, _, _, info = wobble.step(RIGHT)
    assert reward == 0.0 and not info["round_over"]


def test_the_episode_ends_after_ten_targets(wobble):
    reached = 0
    while True:
        obs, reward, terminated, truncated, _ = wobble.step(min(wobble.unwrapped.correct_actions()))
        reached += reward == 1.0
        if terminated or truncated:
            break
    assert terminated and reached == 10
    assert obs[0] == obs[1]  # the final observation shows the cursor on the last target
    assert wobble.unwrapped.correct_actions() == frozenset()


def test_the_step_limit_truncates_at_200(wobble):
    wobble.unwrapped.set_state((0, 3, 0))
    for step in range(1, 201):
        *_, terminated, truncated, _ = wobble.step(LEFT)
        assert truncated == (step == 200) and not terminated


def test_oracle_moves_towards_the_target(wobble):
    unwrapped = wobble.unwrapped
    unwrapped.set_state((10, 12))
    assert unwrapped.correct_actions() == {RIGHT}
    assert unwrapped.classify(RIGHT) == "correct"
    assert unwrapped.classify(LEFT) == "commission"
    unwrapped.set_state((10, 7))
    assert unwrapped.correct_actions() == {LEFT}
    unwrapped.set_state((0, 2))
    assert unwrapped.classify(LEFT) == "omission"  # edge bump


def test_ansi_is_one_line_with_cursor_and_target(make_env):
    env = make_env("wobble", render_mode="ansi")
    env.reset(seed=0)
    env.unwrapped.set_state((4, 6))
    assert env.render() == "....C.+.............\n"
