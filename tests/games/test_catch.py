"""Catch: one egg at a time falls a row per step onto a cart that moves NOOP/left/right."""

from __future__ import annotations

import pytest

from games.catch import LEFT, NOOP, RIGHT


@pytest.fixture
def catch(make_env):
    env = make_env("catch")
    env.reset(seed=0)
    return env


def test_first_egg_starts_in_the_top_row_of_a_random_column_cart_in_the_centre(make_env):
    env = make_env("catch")
    columns = set()
    for seed in range(60):
        egg_row, egg_col, cart = env.reset(seed=seed)[0]
        assert egg_row == 0 and cart == 5
        columns.add(int(egg_col))
    assert columns == set(range(10))


def test_egg_falls_one_row_per_step_while_the_cart_moves(catch):
    egg_row, egg_col, cart = catch.unwrapped.symbolic_state()
    obs, *_ = catch.step(LEFT)
    assert tuple(obs) == (egg_row + 1, egg_col, cart - 1)
    obs, *_ = catch.step(RIGHT)
    assert tuple(obs) == (egg_row + 2, egg_col, cart)
    obs, *_ = catch.step(NOOP)
    assert tuple(obs) == (egg_row + 3, egg_col, cart)


def test_cart_bumps_at_the_edges(catch):
    catch.unwrapped.set_state((0, 5, 0))
    obs, _, _, _, info = catch.step(LEFT)
    assert obs[2] == 0 and info["bumped"]
    catch.unwrapped.set_state((0, 5, 9))
    obs, _, _, _, info = catch.step(RIGHT)
    assert obs[2] == 9 and info["bumped"]
    _, _, _, _, info = catch.step(NOOP)
    assert not info["bumped"]  # NOOP is not a bump


def test_a_caught_egg_scores_plus_one_and_a_new_egg_appears_at_the_top(catch):
    catch.unwrapped.set_state((8, 4, 4))
    obs, reward, terminated, _, info = catch.step(NOOP)
    assert reward == 1.0 and not terminated
    assert info["round_over"] and info["won"]
    assert obs[0] == 0 and obs[2] == 4


def test_a_missed_egg_scores_minus_one_by_default(make_env, catch):
    catch.unwrapped.set_state((8, 4, 6))
    _, reward, _, _, info = catch.step(NOOP)
    assert reward == -1.0 and info["round_over"] and not info["won"]
    win_only = make_env("catch", miss_reward=0.0)
    win_only.reset(seed=0)
    win_only.unwrapped.set_state((8, 4, 6))
    assert win_only.step(NOOP)[1] == 0.0


def test_ten_eggs_make_an_episode_of_exactly_ninety_steps(catch):
    steps, landed = 0, 0
    while True:
        _, _, terminated, truncated, info = catch.step(catch.action_space.sample())
        steps += 1
        landed += info["round_over"]
        if terminated or truncated:
            break
    assert (steps, landed, terminated) == (90, 10, True)
    assert catch.unwrapped.get_state()[3] == 10


def test_oracle_moves_towards_the_egg_and_noops_under_it(catch):
    unwrapped = catch.unwrapped
    unwrapped.set_state((3, 7, 2))
    assert unwrapped.correct_actions() == {RIGHT}
    assert unwrapped.classify(LEFT) == "commission"
    assert unwrapped.classify(NOOP) == "omission"  # a wrong NOOP
    unwrapped.set_state((3, 1, 6))
    assert unwrapped.correct_actions() == {LEFT}
    unwrapped.set_state((3, 6, 6))
    assert unwrapped.correct_actions() == {NOOP}
    assert unwrapped.classify(LEFT) == "commission" and unwrapped.classify(RIGHT) == "commission"


def test_edge_bump_is_an_omission_unless_it_looks_exactly_like_the_correct_noop(catch):
    unwrapped = catch.unwrapped
    unwrapped.set_state((3, 5, 0))  # egg to the right, cart at the left edge
    assert unwrapped.classify(LEFT) == "omission"
    unwrapped.set_state((3, 0, 0))  # under the egg at the edge: left changes nothing
    assert unwrapped.correct_actions() == {NOOP, LEFT}
    assert unwrapped.classify(LEFT) == "correct"
    assert unwrapped.classify(RIGHT) == "commission"


def test_every_egg_can_be_caught_by_following_the_oracle(catch):
    caught = 0
    for _ in range(90):
        _, _, terminated, _, info = catch.step(min(catch.unwrapped.correct_actions()))
        caught += info["won"]
    assert terminated and caught == 10


def test_ansi_marks_egg_and_cart(make_env):
    env = make_env("catch", render_mode="ansi")
    env.reset(seed=0)
    env.unwrapped.set_state((2, 3, 7))
    lines = env.render().splitlines()
    assert lines[2][3] == "o" and lines[9][7] == "U"
