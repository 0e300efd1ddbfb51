"""The manual-vs-ErrP comparison reads the ErrP figures that decoder and subjectivity jobs
store with their results (studies.selectors.errp_decoding_figures)."""

from __future__ import annotations

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.services import job_create
from studies.selectors import errp_decoding_figures

pytestmark = pytest.mark.django_db


def _store(tmp_path, subject, code: str, game: str, seed: int) -> int:
    from eeg.simulate import simulate_session
    from recordings.services import recording_upload

    path = tmp_path / f"{code}_{game}_raw.fif"
    simulate_session(subject, game, 60, seed=seed, pause=2.0).save(path, verbose="error")
    upload = SimpleUploadedFile(path.name, path.read_bytes())
    return recording_upload(upload=upload, subject_code=code, game=game).pk


def _run(kind: str, settings: dict):
    from jobs.tasks import run_job

    job = job_create(kind=kind, settings=settings)
    run_job.run(job.pk)  # the task's body, in this process
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    return job


@pytest.fixture
def evaluations(tmp_path, settings):
    from eeg.simulate import cohort12

    settings.MEDIA_ROOT = tmp_path / "media"
    subjects = cohort12()[:2]
    maze = [_store(tmp_path, s, s.subject_id, "maze", seed=5 + i) for i, s in enumerate(subjects)]
    catch = _store(tmp_path, subjects[0], subjects[0].subject_id, "catch", seed=9)
    decoder = _run("decoder", {"recordings": [*maze, catch], "n_splits": 3})
    subjectivity = _run("subjectivity", {"recordings": maze, "n_splits": 3})
    return decoder, subjectivity


def test_decoder_and_subjectivity_jobs_feed_the_figures(evaluations):
    decoder, subjectivity = evaluations
    figures = errp_decoding_figures(game="maze")
    assert [f["job"] for f in figures] == [subjectivity.pk, decoder.pk]  # newest first
    for figure in figures:
        assert figure["source"] == "simulated cohort" and figure["n_subjects"] == 2
        assert 0.0 <= figure["tpr_correct"] <= 1.0 and 0.0 <= figure["tpr_incorrect"] <= 1.0
        assert figure["latency_ms"] > 500  # the 0.8 s epoch must end before a label exists
    # the decoder's figure is the mean over subjects of its own CV's specificity/sensitivity
    per_subject = decoder.result["within_game"]["per_subject"]
    assert figures[1]["tpr_correct"] == pytest.approx(
        sum(per_subject[s]["maze"]["specificity"] for s in per_subject) / 2
    )
    assert figures[1]["tpr_incorrect"] == pytest.approx(
        sum(per_subject[s]["maze"]["sensitivity"] for s in per_subject) / 2
    )
    (catch,) = errp_decoding_figures(game="catch")  # the catch session: decoder job only
    assert catch["job"] == decoder.pk and catch["n_subjects"] == 1


def test_the_comparison_page_shows_errp_rows_beside_manual_ones(
    admin_client, evaluations, started, browser_records
):
    from studies import services
    from studies.validation import parse_batch

    session, _ = started
    _, parsed = parse_batch({"batch": 1, "records": browser_records(session)})
    services.records_ingest(session=session, batch=1, records=parsed)
    html = admin_client.get("/staff/studies/small/comparison/").content.decode()
    assert "No ErrP evaluations stored yet" not in html
    assert html.count('<tr class="errp">') == 2 and "manual, 1 s interval" in html
    figure = errp_decoding_figures(game="maze")[0]
    assert f"{100 * figure['tpr_incorrect']:.1f}" in html
    assert f"{figure['latency_ms']:.0f}" in html
