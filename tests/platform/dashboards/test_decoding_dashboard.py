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
    # heatmap + one grand-average chart per game + ROC, confusion, waveform per game
    assert html.count("<svg") == 1 + 2 + 3 * 2
    summary = finished_zero_shot_job.result["within_game"]["summary"]
    assert f"{summary['maze']['auc']['mean']:.2f}" in html
    # the heading reads the job's folds (3), never a fixed "10-fold"
    heading = html.split('id="cv-heading">')[1].split("<a")[0]
    assert heading.strip() == "3-fold cross-validation per game"
    assert "10-fold" not in html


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


def _second_job(first, auc_shift: float):
    """Another finished zero-shot job: the first's result with every Maze AUC shifted."""
    import copy

    result = copy.deepcopy(first.result)
    result["within_game"]["summary"]["maze"]["auc"]["mean"] += auc_shift
    return Job.objects.create(
        kind="zeroshot", status="succeeded", settings=first.settings, result=result,
        finished_at=first.finished_at,
    )  # fmt: skip


def test_job_picks_any_finished_job_not_only_the_newest(admin_client, finished_zero_shot_job):
    newer = _second_job(finished_zero_shot_job, -0.2)
    older_auc = finished_zero_shot_job.result["within_game"]["summary"]["maze"]["auc"]["mean"]
    newest = admin_client.get("/dashboards/decoding/").content.decode()
    assert f'From <a href="/jobs/{newer.pk}/">' in newest
    picked = admin_client.get(f"/dashboards/decoding/?job={finished_zero_shot_job.pk}")
    html = picked.content.decode()
    assert f'From <a href="/jobs/{finished_zero_shot_job.pk}/">' in html
    assert f"{older_auc:.2f} ±" in html
    picker = html.split('id="job-picker"')[1].split("</form>")[0]
    assert f'<option value="{finished_zero_shot_job.pk}" selected>' in picker
    assert f'<option value="{newer.pk}">' in picker
    csv = admin_client.get(f"/dashboards/tables/decoding-summary.csv?job={newer.pk}")
    maze = next(line for line in csv.content.decode().splitlines() if line.startswith("maze"))
    assert f"{older_auc - 0.2:.4f}"[:5] in maze  # the CSV is of the job picked


def test_compare_puts_two_jobs_side_by_side_with_the_difference(
    admin_client, finished_zero_shot_job
):
    other = _second_job(finished_zero_shot_job, -0.125)
    html = admin_client.get(
        f"/dashboards/decoding/?job={finished_zero_shot_job.pk}&compare={other.pk}"
    ).content.decode()
    table = html.split('id="decoding-comparison"')[1].split("</table>")[0]
    assert f"A = job {finished_zero_shot_job.pk}, B = job {other.pk}" in table
    maze = table.split("<td>maze</td>")[1].split("</tr>")[0]
    assert '<td class="num">-0.125</td>' in maze  # B - A of the Maze AUC
    assert 'id="zero-shot-comparison"' in html
    header = table.split("</thead>")[0]
    assert '<th colspan="3">AUC</th>' in header and "auc_mean" not in header
    assert 'id="settings-diff"' in html and "The two jobs have the same settings." in html
    alone = admin_client.get(f"/dashboards/decoding/?job={other.pk}").content.decode()
    assert 'id="decoding-comparison"' not in alone  # no ?compare=: nothing compared


@pytest.mark.parametrize("value", ["abc", "999999", "-1", "1 OR 1=1"])
def test_a_job_that_is_not_a_finished_decoding_job_is_a_404_that_says_so(admin_client, value):
    running = Job.objects.create(kind="zeroshot", status="running", settings={})
    rl_job = Job.objects.create(kind="rl", status="succeeded", settings={}, result={})
    for query in (value, str(running.pk), str(rl_job.pk)):
        response = admin_client.get("/dashboards/decoding/", {"job": query})
        assert response.status_code == 404, query
    response = admin_client.get("/dashboards/decoding/", {"compare": str(running.pk)})
    assert response.status_code == 404
    assert admin_client.get("/dashboards/tables/zero-shot.csv", {"job": "x"}).status_code == 404
