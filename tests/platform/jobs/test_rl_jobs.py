"""An RL experiment fans out into parts on the worker(s) and is gathered into one result."""

import pytest

from jobs.kinds import SettingsError
from jobs.models import Job
from jobs.services import job_create
from tests.platform.jobs.waiting import wait_finished

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

TINY = {
    "layout": ["000000", "011110", "000010", "000010", "000000"],
    "start": [1, 1],
    "target": [3, 4],
}


def _experiment(method: str, feedback: dict | None = None) -> dict:
    from rl.settings import BDQNSettings, FeedbackSettings, Settings, ShapingSettings

    settings = Settings(
        method=method,
        env_kwargs=dict(TINY),
        max_episode_steps=30,
        max_episodes=25,
        seeds=(0, 1, 2),
        bdqn=BDQNSettings(buffer_size=2000, learning_starts=50, target_update_period=100),
        shaping=ShapingSettings(epochs=50, n_random_transitions=200),
        **({"feedback": FeedbackSettings(**feedback)} if feedback else {}),
    )
    return settings.to_dict()


def _wait(job: Job, timeout: float = 240.0) -> Job:
    return wait_finished(job, timeout)


def test_an_rl_experiment_runs_in_parts_and_is_gathered(celery_worker, admin_client):
    experiments = [
        _experiment("no_feedback"),
        _experiment("full_access", {"kind": "flip_oracle", "accuracy": 0.9}),
    ]
    job = _wait(job_create(kind="rl", settings={"experiments": experiments}))
    assert job.status == "succeeded", job.error
    parts = job.children.all()
    assert parts.count() > 1 and all(
        part.status == "succeeded" and part.queue == "rl" for part in parts
    )
    summaries = [e["summary"] for e in job.result["experiments"]]
    assert [s["label"] for s in summaries] == ["no_feedback", "full_access"]
    assert all(s["n_runs"] == 3 for s in summaries)
    assert summaries[0]["queries"]["mean"] == 0 and summaries[1]["queries"]["mean"] > 0
    curve = job.result["experiments"][0]["success_rate_mean"]
    assert 0 < len(curve) <= 25 and all(0.0 <= v <= 1.0 for v in curve)

    # The RL dashboard shows this job's curves and table, and the table downloads as CSV.
    html = admin_client.get("/dashboards/rl/").content.decode()
    assert f"/jobs/{job.pk}/" in html and html.count("<polygon") == 2  # one std band per method
    csv_rows = admin_client.get("/dashboards/tables/rl-methods.csv").content.decode().splitlines()
    assert csv_rows[0].startswith("method,feedback,runs,completed,complete_episode_mean")
    assert [row.split(",")[0] for row in csv_rows[1:]] == ["no_feedback", "full_access"]


def test_an_rl_experiment_is_identical_to_training_it_directly(celery_worker):
    from rl.experiment import train
    from rl.settings import Settings

    experiment = _experiment("no_feedback")
    job = _wait(job_create(kind="rl", settings={"experiments": [experiment]}))
    direct = train(Settings.from_dict(experiment))
    assert job.result["experiments"][0]["complete_episodes"] == [
        r.complete_episode for r in direct.runs
    ]


def test_bad_rl_settings_name_the_experiment_and_field():
    with pytest.raises(SettingsError, match=r"settings.experiments\[0\]: method must be one of"):
        job_create(kind="rl", settings={"experiments": [{"method": "telepathy"}]})
    assert Job.objects.count() == 0


def test_an_rl_experiment_is_split_into_the_parts_asked_for():
    from jobs.kinds import KINDS, validate_settings
    from jobs.kinds.rl import RL_CHUNKS

    experiments = [_experiment("no_feedback"), _experiment("simple", {"kind": "flip_oracle"})]
    default = validate_settings("rl", {"experiments": experiments})
    assert default["parts"] == RL_CHUNKS
    assert len(KINDS["rl"].plan(default)) == 6  # 6 runs: never more parts than runs
    two = validate_settings("rl", {"experiments": experiments, "parts": 2})
    parts = KINDS["rl"].plan(two)
    assert {p.kind for p in parts} == {"rl_run"}
    assert len(parts) == 2 and sorted(
        (i, seed)
        for p in parts
        for i, (_, seed) in zip(p.settings["indices"], p.settings["runs"], strict=True)
    ) == [(i, seed) for i in (0, 1) for seed in (0, 1, 2)]
    with pytest.raises(SettingsError, match=r"settings.parts must be an integer in \[1, 256\]"):
        job_create(kind="rl", settings={"experiments": experiments, "parts": 0})
