"""The paper reproduction as a job: fanned out into parts on a real worker, gathered into the
report, results and figures of rl.report, stored as the job's files."""

import json

import pytest

from jobs.kinds import SettingsError
from jobs.models import Job
from jobs.services import job_create
from tests.platform.jobs.waiting import wait_finished

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

TINY = {
    "protocol": "errp-lab",
    "quick": True,
    "n_seeds": 2,
    "max_episodes": 20,
    "subjects": ["S02"],
    "robustness_subjects": [],
    "calibration": [0.9],
    "decoding_subjects": ["S01"],
    "decoding_actions": 60,
    "decoding_folds": 3,
    "overrides": {
        "env_kwargs": {
            "layout": ["000000", "011110", "000010", "000010", "000000"],
            "start": [1, 1],
            "target": [3, 4],
        },
        "max_episode_steps": 30,
        "bdqn": {"buffer_size": 2000, "learning_starts": 50, "target_update_period": 100},
        "shaping": {"epochs": 50, "n_random_transitions": 200},
    },
}


def _wait(job: Job, timeout: float = 300.0) -> Job:
    return wait_finished(job, timeout)


def test_a_reproduction_runs_in_parts_and_stores_the_report(celery_worker, admin_client):
    job = job_create(kind="reproduce", settings=TINY)
    assert job.queue == "rl"
    labels = [e["label"] for e in job.settings["experiments"]]
    assert labels == ["no_feedback", "full_access", "robust_10", "robust_20", "full_access"]
    job = _wait(job)
    assert job.status == "succeeded", job.error
    parts = list(job.children.all())
    kinds = sorted({p.kind for p in parts})
    assert kinds == ["reproduce_decoding", "rl_run"] and len(parts) > 2
    assert all(p.status == "succeeded" and p.queue == "rl" for p in parts)
    assert "split into" in job.log_tail

    result = job.result
    assert result["decoding"]["available"], result["decoding"].get("reason")
    assert set(result["decoding"]["cv_auc"]) == {"maze", "catch", "wobble"}
    maze = result["rl"]["maze"]
    assert set(maze) == {"no_feedback", "full_access", "robust_10", "robust_20"}
    assert all(entry["n_runs"] == 2 for entry in maze.values())
    assert maze["no_feedback"]["queries"]["mean"] == 0 and maze["robust_20"]["queries"]["mean"] > 0
    assert [k for k in result["calibration"] if k.startswith("oracle_")] == ["oracle_p0.90"]

    names = set(job.artifacts.values_list("name", flat=True))
    assert {"report.md", "results.json"} <= names
    assert any(n.endswith(".png") for n in names) and any(n.endswith(".svg") for n in names)
    assert sum(n.startswith("episodes-") for n in names) == 5
    report = admin_client.get(f"/jobs/{job.pk}/files/report.md")
    assert report.status_code == 200
    text = b"".join(report.streaming_content).decode()
    assert "# ErrP Lab: reproduction" in text and "| robust_20 |" in text
    stored = json.loads(
        b"".join(admin_client.get(f"/jobs/{job.pk}/files/results.json").streaming_content)
    )
    assert stored["rl"] == result["rl"]

    detail = admin_client.get(f"/jobs/{job.pk}/").content.decode()
    assert 'id="job-parts"' in detail and all(f'href="/jobs/{p.pk}/"' in detail for p in parts)

    # The RL dashboard links the newest reproduction's report and files.
    html = admin_client.get("/dashboards/rl/").content.decode()
    assert f"/jobs/{job.pk}/files/report.md" in html
    svgs = [n for n in names if n.endswith(".svg")]
    assert all(f'<img src="/jobs/{job.pk}/files/{n}"' in html for n in svgs)
    rows = admin_client.get("/dashboards/tables/reproduction-methods.csv").content.decode()
    assert [line.split(",")[:2] for line in rows.splitlines()[1:]] == [
        ["no_feedback", "simulated subjects"],
        ["full_access", "simulated subjects"],
        ["robust_10", "simulated subjects"],
        ["robust_20", "simulated subjects"],
        ["full_access", "flip oracle p = 0.9"],
    ]


def test_bad_reproduction_settings_name_the_field():
    with pytest.raises(SettingsError, match="settings.subjects: no simulated subject S99"):
        job_create(kind="reproduce", settings={"subjects": ["S99"]})
    with pytest.raises(SettingsError, match="settings.overrides: unknown Settings field"):
        job_create(kind="reproduce", settings={"overrides": {"speed": 11}})
    with pytest.raises(SettingsError, match="settings.calibration"):
        job_create(kind="reproduce", settings={"calibration": [2]})
    with pytest.raises(SettingsError, match="unknown settings field"):
        job_create(kind="reproduce", settings={"quickly": True})
    assert Job.objects.count() == 0
    # a stored job's settings validate to the same: what validation added is recomputed
    # (validated only: a queued quick reproduction would run on the session's worker)
    from jobs.kinds import validate_settings

    first = validate_settings("reproduce", {"n_seeds": 2})
    assert first["protocol"] == "authors" and first["plan"]["protocol"] == "authors"
    assert {e["protocol"] for e in first["experiments"]} == {"authors"}
    with pytest.raises(SettingsError, match="settings.protocol"):
        validate_settings("reproduce", {"protocol": "mine"})
    tampered = {**first, "experiments": [{"method": "no_feedback"}]}
    assert validate_settings("reproduce", tampered) == first


def test_the_runs_that_share_labels_are_trained_in_one_part():
    import json as json_

    from jobs.kinds import KINDS, validate_settings

    settings = validate_settings(
        "reproduce", {"protocol": "errp-lab", "quick": True, "parts": 4, "decoding": False}
    )
    experiments = settings["experiments"]
    parts = KINDS["reproduce"].plan(settings)
    assert {p.kind for p in parts} == {"rl_run"} and all(p.settings["share_labels"] for p in parts)
    chunks = [
        [[i, seed] for i, (_, seed) in zip(p.settings["indices"], p.settings["runs"], strict=True)]
        for p in parts
    ]
    runs = sorted(tuple(run) for chunk in chunks for run in chunk)
    assert runs == sorted((i, seed) for i, e in enumerate(experiments) for seed in e["seeds"])
    assert len(chunks) == 4  # one batch group (every experiment has the same agent settings)
    part_of = {tuple(run): n for n, chunk in enumerate(chunks) for run in chunk}
    shared: dict = {}
    for i, e in enumerate(experiments):
        if e["method"] in ("robust", "simple", "no_baseline", "no_beta"):
            for seed in e["seeds"]:
                key = (json_.dumps(e["feedback"], sort_keys=True), seed)
                shared.setdefault(key, set()).add(part_of[(i, seed)])
    assert shared and all(len(parts) == 1 for parts in shared.values())
    sizes = [len(chunk) for chunk in chunks]
    assert max(sizes) - min(sizes) <= 5  # balanced within one label group's size
