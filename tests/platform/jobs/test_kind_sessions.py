"""What the decoding kinds load: a subject's recordings of one task pooled into one epoch set,
and recordings that cannot be pooled refused by name (``jobs.kinds.sessions``)."""

import tempfile
from pathlib import Path

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.kinds import SettingsError
from jobs.kinds.sessions import load_sessions

pytestmark = pytest.mark.django_db


def _store(game: str, seed: int, *, resample: float | None = None):
    from eeg.simulate import cohort, simulate_session
    from recordings.services import recording_upload

    subject = cohort(2)[0]
    raw = simulate_session(subject, game, 30, seed=seed, pause=2.0)
    if resample:
        raw.resample(resample)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"{subject.subject_id}_{game}_{seed}_raw.fif"
        raw.save(path, verbose="error")
        upload = SimpleUploadedFile(path.name, path.read_bytes())
    return recording_upload(upload=upload, subject_code=subject.subject_id, game=game)


def test_two_sessions_of_one_subject_and_game_are_pooled():
    a, b = _store("maze", 1), _store("maze", 2)
    sessions, loaded = load_sessions([a.pk, b.pk], lambda *_: None, 0.2)
    pooled = sessions["S01"]["maze"]
    one, _ = load_sessions([a.pk], lambda *_: None, 0.2)
    assert len(pooled) == sum(entry["epochs"] for entry in loaded) > len(one["S01"]["maze"])
    assert [entry["recording"] for entry in loaded] == [a.pk, b.pk]


def test_sessions_at_another_sampling_rate_are_refused_by_subject_and_task():
    a, b = _store("maze", 1), _store("maze", 3, resample=128.0)
    with pytest.raises(SettingsError, match="recordings of S01/maze differ in channels"):
        load_sessions([a.pk, b.pk], lambda *_: None, 0.2)
