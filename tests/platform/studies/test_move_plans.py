"""The agent's moves a participant sees: drawn from the game, reproducible from the session's
seed, the same whether the trials share one env (the consent's hot path) or not."""

from studies.move_plans import maze_spec, session_plan, trial_moves

MAZE = {key: maze_spec()[key] for key in ("layout", "start", "target")}


def _plan(seed: int) -> dict:
    return session_plan(
        maze=MAZE, intervals_s=[0.5, 1.0], order=[1, 0], trials_per_instance=3, p_correct=0.8,
        max_moves=40, practice_moves=6, seed=seed,
    )  # fmt: skip


def test_the_same_seed_draws_the_same_plan_and_another_seed_another():
    assert _plan(7) == _plan(7)
    assert _plan(7) != _plan(8)


def test_trials_drawn_on_one_shared_env_equal_trials_drawn_each_on_its_own():
    plan = _plan(7)
    for position, instance in enumerate(plan["instances"]):
        for trial, moves in enumerate(instance["trials"]):
            alone = trial_moves(MAZE, p_correct=0.8, max_moves=40, seed=[7, position, trial])
            assert moves == alone, (position, trial)
    assert [len(i["trials"]) for i in plan["instances"]] == [3, 3]
    assert len(plan["practice"]) <= 6 and plan["instances"][0]["interval_s"] == 1.0


def test_a_move_is_a_step_of_the_maze_with_its_outcome():
    moves = trial_moves(MAZE, p_correct=0.8, max_moves=40, seed=[1, 0, 0])
    assert moves and len(moves) <= 40
    assert moves[0]["from"] == list(MAZE["start"])
    for before, after in zip(moves, moves[1:], strict=False):
        assert after["from"] == before["to"]  # one episode, move after move
    assert {m["outcome"] for m in moves} <= {"correct", "commission", "omission"}
    assert moves[-1]["to"] == list(MAZE["target"]) or len(moves) == 40  # the episode's end
