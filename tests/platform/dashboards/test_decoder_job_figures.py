"""A decoder job stores its figures' data (eeg.figures) and the decoding dashboard draws them:
ROC with chance, confusion at the operating point, error-minus-correct with band and n."""

import copy

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.models import Job

pytestmark = pytest.mark.django_db


@pytest.fixture
def decoder_job(tmp_path, settings):
    """Two simulated subjects' Maze sessions (1.5 s pace) through a real decoder job."""
    from eeg.simulate import cohort, simulate_session
    from jobs.services import job_create
    from jobs.tasks import run_job
    from recordings.services import recording_upload

    settings.MEDIA_ROOT = tmp_path / "media"
    ids = []
    for index in (0, 1):
        subject = cohort(5)[index]
        path = tmp_path / f"{subject.subject_id}_maze_raw.fif"
        simulate_session(subject, "maze", 60, seed=3 + index, pause=2.0).save(path, verbose="error")
        upload = SimpleUploadedFile(path.name, path.read_bytes())
        ids.append(recording_upload(upload=upload, subject_code=subject.subject_id, game="maze").pk)
    job = job_create(kind="decoder", settings={"recordings": ids, "n_splits": 4})
    run_job.run(job.pk)  # the task's body, in this process
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    return job


def test_the_job_stores_figure_data_and_the_dashboard_draws_them(admin_client, decoder_job):
    result = decoder_job.result
    maze = result["figures"]["maze"]
    per_subject = result["within_game"]["per_subject"]
    # the per-epoch decisions were used, then left out of the stored result
    assert all("decision" not in cell for games in per_subject.values() for cell in games.values())
    assert all(len(games["maze"]["fold_auc"]) == 4 for games in per_subject.values())
    assert maze["confusion"]["tp"] + maze["confusion"]["fn"] == sum(
        g["maze"]["n_errors"] for g in per_subject.values()
    )
    assert maze["pace_s"] == pytest.approx(1.5, abs=0.05)

    html = admin_client.get(f"/dashboards/decoding/?job={decoder_job.pk}").content.decode()
    section = html.split('id="figures-maze"')[1].split("</section>")[0]
    assert section.count("<svg") == 3  # ROC, confusion, waveform
    assert "1.5 s pace" in section and "2 subjects" in section
    assert "chance (AUC 0.5)" in section  # the diagonal's legend
    auc = maze["auc"]
    assert f"{auc['mean']:.2f} [{auc['low']:.2f}, {auc['high']:.2f}]" in section
    c = maze["confusion"]
    counts = section.split('class="counts">')[1].split("</span>")[0]
    assert counts.startswith(f"{c['tp']} errors decoded as errors, {c['fn']} missed, {c['tn']} ")
    wave = maze["waveform"]
    n = section.split('class="wave-n">')[1].split("</span>")[0]
    assert n == f"n = {wave['n_error']} error and {wave['n_correct']} correct epochs, 2 subjects"
    # the summary row: the interval across the two subjects and the chance level
    row = html.split('id="decoding-summary"')[1].split('data-game="maze">')[1].split("</tr>")[0]
    assert f"[{auc['low']:.2f}, {auc['high']:.2f}] across 8 folds of 2 subjects" in row
    assert "0.5 (guessing &lt; 0." in row
    assert "4-fold cross-validation per game" in html
    settings = html.split('id="job-settings"')[1].split("</table>")[0]
    assert "<th>cross-validation folds</th><td>4</td>" in settings


def test_manual_vs_errp_rows_name_game_and_pace_and_keep_the_newest_per_setting(decoder_job):
    from jobs.results import errp_figures
    from jobs.selectors import newest_per_setting

    (figure,) = errp_figures(decoder_job)
    assert figure["label"].startswith("maze, 1.5 s pace, decoder job, 4-fold CV, 2 subjects")
    assert figure["pace_s"] == pytest.approx(1.5, abs=0.05)
    assert figure["settings"]["n_splits"] == 4
    assert "recordings" not in figure["settings"] and "seed" not in figure["settings"]
    again = copy.deepcopy(figure)
    other = {**copy.deepcopy(figure), "settings": {**figure["settings"], "n_splits": 10}}
    slower = {**copy.deepcopy(figure), "pace_s": 3.0}
    kept = newest_per_setting([figure, again, other, slower])
    assert kept == [figure, other, slower]  # the repeat of the same evaluation is dropped


def test_the_job_page_shows_the_settings_and_figures(admin_client, decoder_job):
    html = admin_client.get(f"/jobs/{decoder_job.pk}/").content.decode()
    figures = html.split('id="decoder-figures"')[1].split("</section>")[0]
    assert figures.count("<svg") == 3 and "maze" in figures
    assert "cross-validation folds" in html


def test_an_old_decoder_result_without_figures_says_so(admin_client, decoder_job):
    result = copy.deepcopy(decoder_job.result)
    del result["figures"]
    old = Job.objects.create(
        kind="decoder", status="succeeded", settings=decoder_job.settings, result=result,
        finished_at=decoder_job.finished_at,
    )  # fmt: skip
    html = admin_client.get(f"/dashboards/decoding/?job={old.pk}").content.decode()
    assert "ran before decoder jobs stored their figures" in html
    assert 'id="figures-maze"' not in html
