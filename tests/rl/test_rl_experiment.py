"""train(settings): learning on a tiny maze, determinism, batching, methods, results."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from rl.experiment import Result, train, train_runs
from rl.settings import FeedbackSettings


def test_no_feedback_learns_the_tiny_maze(tiny):
    result = train(tiny(max_episodes=60, seeds=(0, 1)))
    for run in result.runs:
        early = np.mean(run.successes[:10])
        late = np.mean(run.successes[-10:])
        assert late > early, (early, late)
        assert late >= 0.8
        assert run.queries == 0
    assert result.summary()["n_runs"] == 2


def test_same_seed_gives_identical_metrics(tiny):
    settings = tiny(max_episodes=12, seeds=(3,))
    a, b = train(settings), train(settings)
    assert a.runs[0].returns == b.runs[0].returns
    assert a.runs[0].steps == b.runs[0].steps
    assert a.runs[0].success_rate == b.runs[0].success_rate


def test_a_run_does_not_depend_on_its_batch(tiny):
    settings = tiny(max_episodes=12)
    alone = train_runs([(settings, 5)])[0]
    together = train_runs(
        [
            (settings, 4),
            (settings, 5),
            (
                settings.replace(
                    method="full_access", feedback=FeedbackSettings(kind="flip_oracle")
                ),
                6,
            ),
        ]
    )[1]
    assert alone.steps == together.steps
    assert alone.returns == together.returns


def test_full_access_queries_every_step(tiny):
    settings = tiny(
        method="full_access",
        feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.9),
        max_episodes=10,
    )
    run = train(settings).runs[0]
    assert run.queries == run.env_steps == sum(run.steps)
    assert run.queries_per_episode[-1] == run.queries
    assert run.queries_before_training == 0


@pytest.mark.parametrize("method", ["robust", "simple", "no_baseline", "no_beta"])
def test_trajectory_methods_query_only_before_training(tiny, method):
    settings = tiny(
        method=method,
        n_trajectories=4,
        feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.9),
        max_episodes=8,
    )
    run = train(settings).runs[0]
    assert run.queries == run.queries_before_training > 0
    assert run.info["n_trajectories"] == 4
    assert run.info["label_accuracy"] > 0.7


def test_robust_shaping_completes_the_tiny_maze(tiny):
    settings = tiny(
        method="robust",
        n_trajectories=10,
        feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.9),
        max_episodes=80,
    )
    run = train(settings).runs[0]
    assert run.completed, run.success_rate[-5:]


def test_complete_episode_and_censoring(tiny):
    result = train(tiny(max_episodes=3, seeds=(0,)))
    run = result.runs[0]
    assert not run.completed  # 32 wins cannot happen in 3 episodes
    summary = result.summary()
    assert summary["n_censored"] == 1
    assert summary["complete_episode"]["mean"] == 3  # counted at the cap, not dropped
    assert run.success_rate == [sum(run.successes[: i + 1]) / 32 for i in range(3)]


def test_result_round_trip_and_files(tiny, tmp_path):
    result = train(tiny(max_episodes=4, seeds=(0, 1)))
    data = json.loads(json.dumps(result.to_dict()))
    again = Result.from_dict(data)
    assert again.settings == result.settings
    assert again.runs[1].returns == result.runs[1].returns
    folder = result.write(tmp_path / "run")
    assert (folder / "settings.json").exists()
    with open(folder / "episodes.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 8
    assert set(rows[0]) == {
        "method",
        "seed",
        "episode",
        "return",
        "success",
        "steps",
        "success_rate",
        "queries",
    }


def test_finished_runs_are_compacted_away_without_changing_the_others(tiny):
    long = tiny(max_episodes=14)
    short = long.replace(max_episodes=2)
    alone = train_runs([(long, 7)])[0]
    mixed = train_runs([(short, 1), (short, 2), (long, 7), (short, 3)])
    assert [r.n_episodes for r in mixed] == [2, 2, 14, 2]
    assert mixed[2].steps == alone.steps and mixed[2].returns == alone.returns


def test_an_explicit_feedback_source_observes_a_single_run(tiny):
    """A live observer (the rig's) replaces the settings' one and is asked every step."""
    from rl.feedback import FeedbackSource, oracle_labels

    class CountingOracle(FeedbackSource):
        name = "counting oracle"

        def __init__(self):
            super().__init__()
            self.seen = []

        def _label(self, saps):
            self.seen.extend(saps)
            return oracle_labels(saps)

    observer = CountingOracle()
    live = FeedbackSettings(kind="live", subject="P01")
    settings = tiny(method="full_access", max_episodes=5, seeds=(0,), feedback=live)
    with pytest.raises(ValueError, match="rig"):
        train(settings)
    result = train(settings, feedback=observer)
    run = result.runs[0]
    assert observer.n_queries == run.queries == len(observer.seen) > 0
    with pytest.raises(ValueError, match="one run"):
        train(tiny(method="full_access", seeds=(0, 1), feedback=live), feedback=CountingOracle())
