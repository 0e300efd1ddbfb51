"""The subjectivity job runs eeg.evaluation.subjectivity on stored Maze sessions; the staff
dashboard shows its tables and per-state maps, and every table downloads as CSV."""

import csv
import html
import io

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.kinds import SettingsError
from jobs.models import Job
from jobs.services import job_create

pytestmark = pytest.mark.django_db


def _store(tmp_path, subject, code: str, game: str, seed: int) -> int:
    from eeg.simulate import simulate_session
    from recordings.services import recording_upload

    path = tmp_path / f"{code}_{game}_raw.fif"
    simulate_session(subject, game, 70, seed=seed, pause=2.0).save(path, verbose="error")
    upload = SimpleUploadedFile(path.name, path.read_bytes())
    return recording_upload(upload=upload, subject_code=code, game=game).pk


@pytest.fixture
def maze_sessions(tmp_path, settings):
    from eeg.simulate import cohort12

    settings.MEDIA_ROOT = tmp_path / "media"
    return [
        _store(tmp_path, subject, f"c12-{subject.subject_id}", "maze", seed=30 + i)
        for i, subject in enumerate(cohort12()[:3])
    ]


@pytest.fixture
def finished_job(maze_sessions):
    from jobs.tasks import run_job

    job = job_create(kind="subjectivity", settings={"recordings": maze_sessions, "n_splits": 3})
    run_job.run(job.pk)  # the task's body, in this process: no broker involved
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    return job


def test_the_job_stores_the_four_analyses_and_the_per_state_counts(finished_job):
    from recordings.models import Recording

    result = finished_job.result
    analyses = result["analyses"]
    assert analyses["n_subjects"] == 3 and result["grid_shape"] == [10, 10]
    epochs = sum(r["epochs"] for r in result["recordings"])
    assert analyses["n_trials"] == epochs == sum(c["actions"] for c in result["trials"])
    # wrong actions per state add up to the sessions' errors (the oracle's count)
    errors = sum(
        round(r.error_fraction * r.n_markers)
        for r in Recording.objects.filter(pk__in=finished_job.settings["recordings"])
    )
    assert sum(c["wrong"] for c in result["trials"]) == errors
    assert all(c["commission"] + c["omission"] == c["wrong"] for c in result["trials"])
    assert all(0 <= c["decoded_error"] <= c["actions"] for c in result["trials"])
    # free maze cells only
    from games.maze import LAYOUT

    assert all(LAYOUT[r][c] == "1" for r, c in (cell["state"] for cell in result["trials"]))
    for decoded in result["per_subject_decoded"].values():
        assert 0.0 <= decoded["tpr_correct"] <= 1.0 and 0.0 <= decoded["tpr_incorrect"] <= 1.0
    (figure,) = result["errp_figures"]
    assert figure["source"] == "simulated cohort" and figure["n_subjects"] == 3
    assert figure["latency_ms"] > figure["epoch_end_ms"] >= 500  # the epoch must end first


def test_the_dashboard_shows_tables_and_maps_from_the_job(admin_client, finished_job):
    html = admin_client.get("/dashboards/subjectivity/").content.decode()
    assert f"/jobs/{finished_job.pk}/" in html
    per_subject = finished_job.result["analyses"]["experiment1"]["per_subject"]
    for subject, res in per_subject.items():
        assert f"<td>{subject}</td>" in html
        assert f"{res['errp']['mean']:.2f} ± {res['errp']['std']:.2f}" in html
    assert html.count("<svg viewBox") == 1 + 4  # subjects figure + four maze maps
    assert "0.75 ± 0.13" in html  # the paper's per-SAP figure printed beside ours


def test_every_subjectivity_table_downloads_as_csv(admin_client, finished_job):
    result = finished_job.result
    expected = {
        "subjectivity-subjects": len(result["analyses"]["experiment1"]["per_subject"]) + 1,
        "subjectivity-saps": 2,
        "subjectivity-states": len(result["trials"]),
        "subjectivity-commission": 2,
    }
    for table, n_rows in expected.items():
        response = admin_client.get(f"/dashboards/tables/{table}.csv")
        assert response.status_code == 200 and response["Content-Type"] == "text/csv"
        rows = list(csv.DictReader(io.StringIO(response.content.decode())))
        assert len(rows) == n_rows, table
    states = list(
        csv.DictReader(
            io.StringIO(
                admin_client.get("/dashboards/tables/subjectivity-states.csv").content.decode()
            )
        )
    )
    assert sum(int(r["wrong"]) for r in states) == sum(c["wrong"] for c in result["trials"])


def test_without_results_the_page_says_how_to_get_them(admin_client):
    html = admin_client.get("/dashboards/subjectivity/").content.decode()
    assert "No subjectivity analysis has finished yet" in html
    assert admin_client.get("/dashboards/tables/subjectivity-states.csv").content == b""


def test_the_page_needs_staff(client):
    assert client.get("/dashboards/subjectivity/").status_code == 302
    assert client.get("/dashboards/tables/subjectivity-subjects.csv").status_code == 302


def test_bad_settings_are_refused_naming_the_problem(tmp_path, settings):
    from eeg.simulate import cohort12

    settings.MEDIA_ROOT = tmp_path / "media"
    a, b = cohort12()[:2]
    maze = _store(tmp_path, a, "c12-S01", "maze", seed=1)
    catch = _store(tmp_path, b, "c12-S02", "catch", seed=2)
    with pytest.raises(SettingsError, match="one game; these sessions are of catch, maze"):
        job_create(kind="subjectivity", settings={"recordings": [maze, catch]})
    with pytest.raises(SettingsError, match="at least two subjects, got 1"):
        job_create(kind="subjectivity", settings={"recordings": [maze]})
    with pytest.raises(SettingsError, match="no recording 999"):
        job_create(kind="subjectivity", settings={"recordings": [maze, 999]})
    assert Job.objects.count() == 0


def test_the_sessions_page_fills_the_start_form_for_the_ticked_sessions(
    admin_client, maze_sessions
):
    """Nothing starts from the sessions page: the start form opens with the ticked sessions
    and every setting at its default, for staff to read before they start."""
    import json

    page = admin_client.get("/recordings/").content.decode()
    assert 'formaction="/jobs/start-on-sessions/" name="kind" value="subjectivity"' in page
    response = admin_client.post(
        "/jobs/start-on-sessions/", {"kind": "subjectivity", "recording": maze_sessions[::-1]}
    )
    assert response.status_code == 200 and Job.objects.count() == 0
    form = response.content.decode()
    assert 'id="from-sessions"' in form
    box = form.split('id="job-settings"', 1)[1].split(">", 1)[1].split("</textarea>", 1)[0]
    shown = json.loads(html.unescape(box))
    assert shown == {"recordings": sorted(maze_sessions), "n_splits": 10, "seed": 0}
    started = admin_client.post(
        "/jobs/start/", {"kind": "subjectivity", "settings": json.dumps(shown)}
    )
    job = Job.objects.get()
    assert started["Location"] == f"/jobs/{job.pk}/" and job.settings == shown

    refused = admin_client.post(
        "/jobs/start-on-sessions/", {"kind": "subjectivity", "recording": maze_sessions[:1]}
    )
    assert refused.status_code == 400 and Job.objects.count() == 1
    assert "at least two subjects" in refused.content.decode()
    assert admin_client.post("/jobs/start-on-sessions/", {"kind": "rl"}).status_code == 400
