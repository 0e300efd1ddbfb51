"""Decoder and zero-shot jobs run the EEG evaluation on stored sessions, on a real worker."""

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.kinds import SettingsError
from jobs.models import Job
from jobs.services import job_create
from tests.platform.jobs.waiting import wait_finished

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def _store(subject_index: int, game: str, seed: int):
    from eeg.simulate import cohort, simulate_session
    from recordings.services import recording_upload

    subject = cohort(5)[subject_index]
    raw = simulate_session(subject, game, 80, seed=seed, pause=2.0)
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{subject.subject_id}_{game}_raw.fif"
        raw.save(path, verbose="error")
        upload = SimpleUploadedFile(path.name, path.read_bytes())
    return recording_upload(upload=upload, subject_code=subject.subject_id, game=game)


def _wait(job: Job, timeout: float = 180.0) -> Job:
    return wait_finished(job, timeout)


@pytest.fixture
def four_sessions():
    return [
        _store(i, game, seed=10 * i + k) for i in (0, 1) for k, game in enumerate(("catch", "maze"))
    ]


def test_a_zero_shot_job_fills_the_matrix_from_stored_sessions(celery_worker, four_sessions):
    job = job_create(
        kind="zeroshot", settings={"recordings": [r.pk for r in four_sessions], "n_splits": 3}
    )
    job = _wait(job)
    assert job.status == "succeeded", job.error
    result = job.result
    matrix = result["zero_shot"]["matrix"]
    assert set(matrix) == {"catch", "maze"} and matrix["catch"]["maze"]["n"] == 2
    assert 0.5 < matrix["catch"]["maze"]["mean"] <= 1.0  # decoded EEG, well above chance
    assert set(result["within_game"]["summary"]) == {"catch", "maze"}
    assert set(result["grand_average"]["per_game"]) == {"catch", "maze"}


def test_a_decoder_job_stores_loadable_models(celery_worker, four_sessions, settings):
    from pathlib import Path

    from eeg.models import load_model

    maze = [r.pk for r in four_sessions if r.game == "maze"]
    job = _wait(job_create(kind="decoder", settings={"recordings": maze, "n_splits": 3}))
    assert job.status == "succeeded", job.error
    assert job.result["models"] == ["decoder-S01-maze.errp.npz", "decoder-S02-maze.errp.npz"]
    artifact = job.artifacts.get(name="decoder-S01-maze.errp.npz")
    model = load_model(Path(settings.MEDIA_ROOT) / artifact.file.name)
    assert hasattr(model, "decision_function")


def test_decoding_jobs_refuse_unknown_recordings():
    with pytest.raises(SettingsError, match="no recording 999"):
        job_create(kind="zeroshot", settings={"recordings": [999]})
    with pytest.raises(SettingsError, match="non-empty list"):
        job_create(kind="decoder", settings={"recordings": []})
