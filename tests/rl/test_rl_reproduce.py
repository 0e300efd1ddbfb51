"""The reproduction plan, the sweep and the report (results.json keys)."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from rl.experiment import Result, RunResult
from rl.report import write_report
from rl.reproduce import FULL_PLAN, QUICK_PLAN, experiments, labels_stage
from rl.settings import FeedbackSettings
from rl.sweep import plan_chunks, run_sweep

REQUIRED = (
    "no_feedback",
    "full_access",
    "robust_10",
    "robust_20",
    "simple_20",
    "no_baseline_20",
    "no_beta_20",
)


def test_plans_cover_every_method_with_the_same_agent_settings():
    for plan in (FULL_PLAN, QUICK_PLAN):
        settings = experiments(plan)
        labels = {s.label for s in settings}
        assert set(REQUIRED) <= labels
        assert len({s.bdqn for s in settings}) == 1
        assert len({json.dumps(s.shaping.to_dict(), sort_keys=True) for s in settings}) == 1
        assert plan.n_seeds >= 3
        observers = {s.feedback.kind for s in settings if s.method != "no_feedback"}
        assert observers == {"simulated_subject", "flip_oracle"}
        calibration = [s for s in settings if s.feedback.kind == "flip_oracle"]
        assert sorted(s.feedback.accuracy for s in calibration) == [0.6, 0.7, 0.8, 0.9]


def test_sweep_matches_train_and_splits_into_chunks(tiny):
    a = tiny(max_episodes=4, seeds=(0, 1))
    b = tiny(
        method="full_access",
        feedback=FeedbackSettings(kind="flip_oracle"),
        max_episodes=4,
        seeds=(0, 1, 2),
    )
    chunks = plan_chunks([a, b], workers=2)
    assert sorted(len(c) for c in chunks) == [2, 3]
    results = run_sweep([a, b], workers=1, show_progress=False)
    assert [len(r.runs) for r in results] == [2, 3]
    assert results[1].runs[2].queries == results[1].runs[2].env_steps


def test_labels_stage_fills_the_shared_cache(tiny, tmp_path):
    from rl.settings import ShapingSettings

    fb = FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    from rl.labels import shared_labels

    shaping = ShapingSettings(epochs=10, n_random_transitions=20)
    settings = [
        tiny(method="robust", n_trajectories=3, feedback=fb, shaping=shaping, seeds=(0, 1)),
        tiny(method="simple", n_trajectories=5, feedback=fb, shaping=shaping, seeds=(0, 1)),
    ]
    with pytest.raises(RuntimeError, match="shared labels folder"):
        labels_stage(settings, workers=1, show_progress=False)
    with shared_labels(tmp_path):
        done = labels_stage(settings, workers=1, show_progress=False)
    assert sorted(d["seed"] for d in done) == [0, 1]
    assert len(list(tmp_path.glob("labels-*.json"))) == 2


def test_labels_stage_labels_coverage_selection_too(tiny, tmp_path):
    """Coverage selection shows other trajectories than the first K: the stage labels them
    as well, so no run has to."""
    from rl.labels import cache_key, shared_labels
    from rl.settings import ShapingSettings

    fb = FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    first = tiny(method="advantage", n_trajectories=3, feedback=fb, seeds=(0,))
    coverage = first.replace(shaping=ShapingSettings(trajectory_selection="coverage", mcts_pool=10))
    with shared_labels(tmp_path):
        done = labels_stage([first, coverage], workers=1, show_progress=False)
    assert sorted(d["selection"] for d in done) == ["coverage", "first"]
    for s in (first, coverage):
        assert (tmp_path / f"labels-{cache_key(s, 0)}.json").exists()


def _fake(settings, completes, queries):
    runs = []
    for seed, (ce, q) in enumerate(zip(completes, queries, strict=True)):
        n = ce or settings.max_episodes
        rate = [min(1.0, (i + 1) / n) for i in range(n)]
        runs.append(
            RunResult(
                seed=seed,
                returns=[1.0] * n,
                successes=[True] * n,
                steps=[30] * n,
                success_rate=rate,
                queries_per_episode=[q] * n,
                complete_episode=ce,
                queries=q,
                env_steps=30 * n,
            )
        )
    return Result(settings.replace(seeds=tuple(range(len(runs)))), runs)


def test_report_writes_the_required_keys(tmp_path):
    results = []
    for s in experiments(QUICK_PLAN):
        if s.method == "no_feedback":
            results.append(_fake(s, [200, None, 180], [0, 0, 0]))
        elif s.method == "full_access":
            results.append(_fake(s, [100, 120, 90], [2000, 2100, 1900]))
        else:
            results.append(_fake(s, [80, 90, 85], [500, 600, 550]))
    data = write_report(
        tmp_path, results, {"available": False, "reason": "test"}, {"plan": {"quick": True}}
    )
    saved = json.loads((tmp_path / "results.json").read_text())
    for method in REQUIRED:
        entry = saved["rl"]["maze"][method]
        assert entry["complete_episode"]["mean"] is not None
        assert "std" in entry["complete_episode"]
        assert entry["queries"]["mean"] is not None
    nf = saved["rl"]["maze"]["no_feedback"]
    assert nf["n_censored"] == 1 and nf["complete_episode"]["mean"] == (200 + 300 + 180) / 3
    assert saved["rl"]["maze"]["full_access"]["queries"]["mean"] == 2000  # oracle runs excluded
    assert "oracle_p0.80" in saved["calibration"]
    assert data["headline"]["query_reduction_robust_20"] > 0.7
    report = (tmp_path / "report.md").read_text()
    assert "Gap" in report and "robust_20" in report
    assert (tmp_path / "fig_full_access.png").exists() and (
        tmp_path / "fig_calibration.svg"
    ).exists()


def test_authors_plans_are_the_pre_registered_grids():
    from rl.reproduce import AUTHORS_FULL_PLAN, AUTHORS_QUICK_PLAN, plan_for
    from rl.settings import PRIMARY_METHOD

    assert plan_for("authors", quick=False) is AUTHORS_FULL_PLAN
    assert plan_for("errp-lab", quick=True) is QUICK_PLAN
    full = experiments(AUTHORS_FULL_PLAN)
    assert {s.protocol for s in full} == {"authors"}
    assert len({json.dumps(s.authors.to_dict(), sort_keys=True) for s in full}) == 1
    calibration = [
        s for s in full if s.feedback.kind == "flip_oracle" and s.method == "full_access"
    ]
    assert sorted(s.feedback.accuracy for s in calibration) == [0.5, 0.6, 0.7, 0.8, 0.9]
    assert all(len(s.seeds) == 20 for s in calibration)
    labels = {(s.label, s.feedback.label) for s in full}
    for subject in ("S01", "S02", "S03", "S04", "S05"):
        for label in (
            "full_access",
            "robust_10",
            "robust_20",
            f"{PRIMARY_METHOD}_10",
            f"{PRIMARY_METHOD}_20",
        ):
            assert (label, subject) in labels
    shaping = [s for s in full if s.feedback.kind == "simulated_subject"]
    assert all(s.seeds == tuple(range(10)) for s in shaping)
    quick = experiments(AUTHORS_QUICK_PLAN)
    assert {s.max_episodes for s in quick} == {300}
    import pytest

    with pytest.raises(ValueError, match="unknown protocol"):
        plan_for("mine", quick=True)


def test_the_label_noise_round_is_the_primary_variant_with_epsilon_on_round_1s_labels():
    from rl.labels import cache_key
    from rl.reproduce import (
        AUTHORS_FULL_PLAN,
        LABEL_NOISE_ROUND,
        authors_label_noise_experiments,
        experiments,
    )

    round2 = authors_label_noise_experiments()
    assert {s.label for s in round2} == {
        f"advantage_20_noise{LABEL_NOISE_ROUND:g}",
        f"advantage_20_coverage_noise{LABEL_NOISE_ROUND:g}",
    }
    assert {s.feedback.label for s in round2} == {"S01", "S02", "S03", "S04", "S05", "oracle_p0.80"}
    assert all(s.seeds == tuple(range(10)) and s.max_episodes == 1000 for s in round2)
    # The same labelled trajectories as round 1's primary variant: epsilon is not in the key.
    round1 = {
        (s.shaping.trajectory_selection, s.feedback.label): s
        # Round 1 ran with the per-action exploration term (rl.reproduce.ROUNDS_1_2_AGENT).
        for s in experiments(replace(AUTHORS_FULL_PLAN, exploration_covariance="per_action"))
        if s.method == "advantage" and s.n_trajectories == 20
    }
    twins = 0
    for s in round2:
        twin = round1.get((s.shaping.trajectory_selection, s.feedback.label))
        if twin is None:  # round 1 had no coverage selection from the oracle
            continue
        twins += 1
        assert cache_key(s, 3) == cache_key(twin, 3)
        assert s.replace(shaping=twin.shaping, name=twin.name) == twin
    assert twins == 11


def test_report_of_the_authors_protocol_has_medians_primary_and_their_runs(tmp_path):
    from rl.reproduce import AUTHORS_QUICK_PLAN

    results = []
    for s in experiments(AUTHORS_QUICK_PLAN):
        if s.method == "no_feedback":
            results.append(_fake(s, [150, None, 170], [0, 0, 0]))
        elif s.method == "full_access":
            results.append(_fake(s, [100, 120, 90], [2000, 2100, 1900]))
        else:
            results.append(_fake(s, [50, 60, 55], [500, 600, 550]))
    data = write_report(
        tmp_path, results, {"available": False, "reason": "test"}, {"plan": {"quick": True}}
    )
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["protocol"] == "authors"
    nf = saved["rl"]["maze"]["no_feedback"]
    assert nf["complete_episode"]["median"] == 170  # the capped run is censored, not averaged
    assert nf["completion_rate"] == 2 / 3
    primary = saved["rl"]["maze"]["primary_20"]
    assert primary["variant"] == "advantage_20" and primary["complete_episode"]["median"] == 55
    assert data["headline"]["speed_up_primary_20"] == 170 / 55
    assert saved["calibration"]["authors"]["no_feedback"]["runs"] == [135, 178, 139, 240, 162]
    report = (tmp_path / "report.md").read_text()
    assert "primary_20" in report and "theirs" in report
    assert (tmp_path / "fig_calibration.png").exists()


def test_a_tiny_reproduction_on_the_authors_protocol_runs_end_to_end(tmp_path):
    from rl.reproduce import Plan, reproduce

    plan = Plan(
        protocol="authors",
        n_seeds=1,
        subjects=(),
        robustness_subjects=(),
        calibration=(0.8,),
        calibration_seeds=1,
        max_episodes=2,
        oracle_accuracy=0.8,
    )
    data = reproduce(tmp_path, plan=plan, workers=1, show_progress=False, skip_decoding=True)
    assert data["protocol"] == "authors"
    assert set(data["oracle_shaping"]) == {"robust_20-oracle_p0.80", "advantage_20-oracle_p0.80"}
    assert data["calibration"]["oracle_p0.80"]["n_runs"] == 1
    assert (tmp_path / "report.md").exists()


def test_a_sweep_on_two_processes_gives_the_numbers_of_one_and_counts_every_episode(tiny):
    settings = [tiny(max_episodes=3, seeds=(0,)), tiny(max_episodes=3, seeds=(1,))]
    seen = []
    two = run_sweep(settings, workers=2, show_progress=False, progress=lambda d, t: seen.append(d))
    one = run_sweep(settings, workers=1, show_progress=False)
    assert [r.runs[0].returns for r in two] == [r.runs[0].returns for r in one]
    assert seen[-1] == 6 and seen == sorted(seen)  # every episode of both runs, in order


def test_the_labels_bar_moves_once_per_observer_and_seed_not_per_worker(
    tiny, tmp_path, monkeypatch
):
    from rl import reproduce
    from rl.labels import shared_labels
    from rl.settings import ShapingSettings

    updates = []

    class Bar:
        def update(self, n):
            updates.append(n)

        def close(self):
            pass

    monkeypatch.setattr(reproduce, "_bar", lambda *args: Bar())
    fb = FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    shaping = ShapingSettings(epochs=10, n_random_transitions=20)
    settings = [tiny(method="robust", n_trajectories=2, feedback=fb, shaping=shaping,
                     seeds=(0, 1, 2, 3))]  # fmt: skip
    with shared_labels(tmp_path):
        done = labels_stage(settings, workers=2, show_progress=True)
    assert len(done) == 4 and updates == [1, 1, 1, 1]  # two workers, two jobs each


def test_a_tiny_reproduction_with_a_seed_list_writes_a_speedup_interval_for_every_method(tmp_path):
    from rl.reproduce import Plan, reproduce

    # Flip-oracle observers only (no EEG decoding), a 2-episode cap: the plumbing, fast.
    plan = Plan(
        protocol="authors",
        n_seeds=2,
        subjects=(),
        robustness_subjects=(),
        calibration=(0.8,),
        max_episodes=2,
        oracle_accuracy=0.8,
        trajectory_counts=(20,),
    )
    reproduce(
        tmp_path, plan=plan, workers=1, show_progress=False, skip_decoding=True, seed_list=[7, 8]
    )
    saved = json.loads((tmp_path / "results.json").read_text())
    entries = {**saved["oracle_shaping"]}
    entries.update({k: v for k, v in saved["calibration"].items() if k.startswith("oracle_")})
    assert set(entries) == {"robust_20-oracle_p0.80", "advantage_20-oracle_p0.80", "oracle_p0.80"}
    for name, entry in entries.items():
        speedup = entry["speedup_vs_no_feedback"]
        assert {"median", "low", "high"} <= set(speedup), name
        assert speedup["paired"]  # seeds 7 and 8 in every arm
    assert "speed-up vs no feedback" in (tmp_path / "report.md").read_text()
