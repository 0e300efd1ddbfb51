"""The decoding dashboard shows the stored results of the platform's own zero-shot job."""

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.models import Job

pytestmark = pytest.mark.django_db


@pytest.fixture
def finished_zero_shot_job(tmp_path, settings):
    """Stores four short simulated sessions and runs a zero-shot job's task body in-process."""
    from eeg.simulate import cohort, simulate_session
    from jobs.services import job_create
    from jobs.tasks import run_job
    from recordings.services import recording_upload

    settings.MEDIA_ROOT = tmp_path / "media"
    ids = []
    for index in (0, 1):
        subject = cohort(5)[index]
        for game in ("catch", "maze"):
            path = tmp_path / f"{subject.subject_id}_{game}_raw.fif"
            simulate_session(subject, game, 60, seed=index * 7 + len(game), pause=2.0).save(
                path, verbose="error"
            )
            upload = SimpleUploadedFile(path.name, path.read_bytes())
            ids.append(
                recording_upload(upload=upload, subject_code=subject.subject_id, game=game).pk
            )
    job = job_create(kind="zeroshot", settings={"recordings": ids, "n_splits": 3})
    run_job.run(job.pk)  # the task's body, in this process: no broker involved
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    return job


def test_without_results_the_page_says_how_to_get_them(admin_client):
    html = admin_client.get("/dashboards/decoding/").content.decode()
    assert "No decoding results are stored yet" in html


def test_the_page_shows_tables_heatmap_and_waveforms_from_the_job(
    admin_client, finished_zero_shot_job
):
    html = admin_client.get("/dashboards/decoding/").content.decode()
    assert f"/jobs/{finished_zero_shot_job.pk}/" in html
    assert "0.89 ± 0.05" in html  # the paper's Maze AUC printed beside ours
    assert html.count("<svg") == 3  # heatmap + one waveform chart per game
    summary = finished_zero_shot_job.result["within_game"]["summary"]
    assert f"{summary['maze']['auc']['mean']:.2f}" in html


def test_every_table_downloads_as_csv(admin_client, finished_zero_shot_job):
    response = admin_client.get("/dashboards/tables/zero-shot.csv")
    assert response["Content-Type"] == "text/csv"
    lines = response.content.decode().strip().splitlines()
    assert lines[0] == "train,test,auc_mean,auc_std,subjects,paper_auc_mean"
    assert len(lines) == 1 + 4
    assert any(line.startswith("catch,maze,") and line.endswith(",0.8078") for line in lines)
    assert admin_client.get("/dashboards/tables/nope.csv").status_code == 404


@pytest.mark.parametrize("url", ["/dashboards/decoding/", "/dashboards/tables/zero-shot.csv"])
def test_dashboards_need_staff(client, url):
    assert client.get(url).status_code == 302
    assert Job.objects.count() == 0
