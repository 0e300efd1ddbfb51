"""The reproduction report says where a method's episodes to complete go."""

from rl.report import aggregate, streak_episode, write_report
from rl.result import Result, RunResult
from rl.settings import Settings


def test_a_streak_ends_at_the_episode_of_its_last_win():
    won = [False, True, True, False, True, True, True, False]
    assert streak_episode(won, 3) == 7
    assert streak_episode(won, 2) == 3
    assert streak_episode(won, 4) is None
    assert streak_episode([], 1) is None


def _run(seed, successes, complete):
    n = len(successes)
    return RunResult(
        seed=seed, returns=[0.0] * n, successes=successes, steps=[10] * n,
        success_rate=[0.0] * n, queries_per_episode=[0] * n, complete_episode=complete,
        queries=0, env_steps=10 * n,
    )  # fmt: skip


def test_the_authors_report_splits_completion_into_the_streak_and_the_greedy_check(tmp_path):
    settings = Settings(protocol="authors", method="no_feedback", seeds=(0, 1), max_episodes=12)
    settings = settings.replace(success_window=3)
    runs = [
        # streak at 5 (episodes 3-5 won), the greedy check passes at 8: a wait of 3
        _run(0, [False, False, True, True, True, True, True, True], 8),
        # streak at 4, complete at once
        _run(1, [False, True, True, True], 4),
        # never three in a row by the cap: censored, no streak
        _run(2, [True, False] * 6, None),
    ]
    results = [Result(settings.replace(seeds=(0, 1, 2)), runs)]
    entry = aggregate(results)["rl"]["maze"]["no_feedback"]
    assert entry["streak_episode"]["median"] == 4.5 and entry["streak_episode"]["mean"] == 4.5
    assert entry["check_wait"]["median"] == 1.5  # (3 + 0) / 2, the censored run has none
    write_report(tmp_path, results, {"available": False, "reason": "test"}, {"plan": {}})
    report = (tmp_path / "report.md").read_text()
    assert "first 3 wins in a row" in report and "| no_feedback | 4.5 (4.5" in report


def test_the_split_is_left_out_on_errp_labs_protocol():
    settings = Settings(method="no_feedback", seeds=(0,), max_episodes=5)
    entry = aggregate([Result(settings, [_run(0, [True] * 5, 5)])])["rl"]["maze"]["no_feedback"]
    assert "streak_episode" not in entry
