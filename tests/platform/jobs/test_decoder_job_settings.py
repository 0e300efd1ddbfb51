"""The decoder and zero-shot jobs take the decoder's settings (the paper's by default), group
recordings per task, and refuse recordings that are one session stored twice (issue 22)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.kinds import SettingsError
from jobs.models import Job
from jobs.services import job_create
from tests.platform.jobs.waiting import wait_finished


def _upload(raw, name: str, subject: str, **fields):
    from recordings.services import recording_upload

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        raw.save(path, verbose="error")
        upload = SimpleUploadedFile(path.name, path.read_bytes())
    return recording_upload(upload=upload, subject_code=subject, **fields)


def _session(seed: int, actions: int = 24):
    from eeg.simulate import cohort, simulate_session

    return simulate_session(cohort(5)[0], "maze", actions, seed=seed, pause=2.0)


def _as_oddball(raw):
    import mne

    from eeg.io import saps_from_raw

    copy = raw.copy()
    saps = saps_from_raw(copy)
    copy.set_annotations(
        mne.Annotations(
            [s.onset for s in saps],
            [0.0] * len(saps),
            ["Stimulus/S 96" if s.is_error else "Stimulus/S  1" for s in saps],
        )
    )
    copy.info["description"] = None
    return copy


@pytest.fixture
def stored(db):
    return _upload(_session(3), "S01_maze_raw.fif", "S01", game="maze")


def _copy_of(recording, digit: str = "0"):
    """The same session stored a second time, as the platform did before it compared
    fingerprints (a BrainVision copy of a FIF: other bytes, the same signals)."""
    from recordings.models import Recording

    copy = Recording.objects.get(pk=recording.pk)
    copy.pk = None
    copy.sha256 = digit * 64
    copy.file_format = "brainvision"
    copy.original_name = "S01_maze.zip"
    copy.save()
    return copy


# ------------------------------------------------------------------------------- settings
def test_the_defaults_are_the_papers(stored):
    from eeg.decoding import DecoderSettings
    from eeg.preprocessing import PreprocessingSettings
    from jobs.kinds.decoding import DECODER_DEFAULTS, decoder_of, preprocessing_of

    job = job_create(kind="decoder", settings={"recordings": [stored.pk]})
    for name, value in DECODER_DEFAULTS.items():
        assert job.settings[name] == value, name
    assert preprocessing_of(job.settings) == PreprocessingSettings()
    assert decoder_of(job.settings).get_settings() == DecoderSettings()
    # a job stored before the options existed runs with the paper's too
    assert preprocessing_of({"recordings": [1]}) == PreprocessingSettings()
    assert decoder_of({"recordings": [1]}).get_settings() == DecoderSettings()


def test_chosen_settings_are_stored_and_built(stored):
    from jobs.kinds.decoding import decoder_of, preprocessing_of

    job = job_create(
        kind="zeroshot",
        settings={
            "recordings": [stored.pk], "band": [1, 10], "window": [0.1, 0.6],
            "baseline": None, "channels": ["Fz", "Cz"], "classifier": "lr",
            "C_grid": [10, 0.5], "nfilter": 2, "nelec": 4, "ts_metric": "riemann",
        },
    )  # fmt: skip
    pre = preprocessing_of(job.settings)
    assert (pre.l_freq, pre.h_freq, pre.tmin, pre.tmax, pre.baseline) == (1, 10, 0.1, 0.6, None)
    decoder = decoder_of(job.settings).get_settings()
    assert decoder.classifier == "lr" and decoder.C_grid == (0.5, 10.0)
    assert (decoder.nfilter, decoder.nelec, decoder.ts_metric) == (2, 4, "riemann")
    assert job.settings["channels"] == ["Fz", "Cz"]


@pytest.mark.parametrize(
    ("change", "field", "says"),
    [
        ({"band": [40, 1]}, "band", "start < end"),
        ({"band": [0, 40]}, "band", "0.01"),
        ({"band": [1]}, "band", "[start, end]"),
        ({"band": ["1", "10"]}, "band", "[start, end]"),
        ({"band": [1, 70]}, "band", "Nyquist"),  # the simulated sessions are at 125 Hz
        ({"window": [0.8, 0.0]}, "window", "start < end"),
        ({"window": None}, "window", "[start, end]"),
        ({"baseline": [0, 0]}, "baseline", "start < end"),
        ({"channels": ["Fz", "Fz"]}, "channels", "twice"),
        ({"channels": ["Qq9"]}, "channels", "no channel Qq9"),
        ({"channels": []}, "channels", "null"),
        ({"channels": "Fz,Cz"}, "channels", "null"),
        ({"classifier": "svm"}, "classifier", "paper, lr"),
        ({"C_grid": [1.0]}, "C_grid", "other classifier"),
        ({"classifier": "lr", "alpha": 0.1}, "alpha", "other classifier"),
        ({"alpha_grid": [0.1] * 11}, "alpha_grid", "at most 10"),
        ({"alpha_grid": [-1]}, "alpha_grid", "numbers in [1e-08"),
        ({"alpha": True}, "alpha", "number"),
        ({"nfilter": 0}, "nfilter", "[1, 16]"),
        ({"nelec": 1.5}, "nelec", "[1, 64]"),
        ({"ts_metric": "euclid"}, "ts_metric", "logeuclid"),
    ],
)
def test_bad_decoder_settings_are_refused_naming_the_field(stored, change, field, says):
    for kind in ("decoder", "zeroshot"):
        with pytest.raises(SettingsError) as refused:
            job_create(kind=kind, settings={"recordings": [stored.pk], **change})
        assert f"settings.{field}" in str(refused.value), refused.value
        assert says in str(refused.value), refused.value
        assert refused.value.field == f"settings.{field}", refused.value.field
    assert Job.objects.count() == 0


def test_unknown_settings_are_refused(stored):
    with pytest.raises(SettingsError, match="band_pass"):
        job_create(kind="decoder", settings={"recordings": [stored.pk], "band_pass": [1, 2]})


# -------------------------------------------------------------------------- overlaps
@pytest.mark.parametrize("kind", ["decoder", "zeroshot"])
def test_a_job_on_two_copies_of_one_session_is_refused(stored, kind):
    copy = _copy_of(stored)
    with pytest.raises(SettingsError) as refused:
        job_create(kind=kind, settings={"recordings": [stored.pk, copy.pk]})
    text = str(refused.value)
    assert f"recording {copy.pk}" in text and f"recording {stored.pk}" in text
    assert "same session" in text
    assert Job.objects.count() == 0


def test_a_copy_among_other_sessions_is_found(stored):
    other = _upload(_session(4), "S01_maze_2_raw.fif", "S01", game="maze")
    copy = _copy_of(stored)
    ok = job_create(kind="decoder", settings={"recordings": [stored.pk, other.pk]})
    assert ok.pk
    with pytest.raises(SettingsError, match=f"recording {copy.pk}"):
        job_create(kind="decoder", settings={"recordings": [other.pk, copy.pk, stored.pk]})


def test_the_subjectivity_job_refuses_sessions_of_a_datasets_own_task(db):
    """Its analyses are per state of a game's agent; an oddball's events carry no state."""
    maze = _upload(_session(5), "S01_maze_raw.fif", "S01", game="maze")
    other = _upload(_session(6), "S02_maze_raw.fif", "S02", game="maze")
    oddball = _upload(
        _as_oddball(_session(7)), "sub-S03_task-oddball_eeg.fif", "S03", game="auto",
        error_events="S 96", correct_events="S 1",
    )  # fmt: skip
    assert job_create(kind="subjectivity", settings={"recordings": [maze.pk, other.pk]}).pk
    with pytest.raises(SettingsError) as refused:
        job_create(kind="subjectivity", settings={"recordings": [maze.pk, oddball.pk]})
    assert f"{oddball.pk} (oddball)" in str(refused.value) and "games" in str(refused.value)


# ---------------------------------------------------------------------- on a real worker


def _wait(job: Job, timeout: float = 240.0) -> Job:
    return wait_finished(job, timeout)


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_a_task_recording_decodes_with_chosen_settings_and_transfers_between_tasks(
    celery_worker, settings
):
    """One subject's maze session (sap/v1) and an oddball of its own events (BrainVision
    style codes, mapped at upload): the decoder job groups them per task and writes a model
    with the job's band; the zero-shot job transfers between the two tasks."""
    from eeg.models import load_model

    maze = _upload(_session(11, 60), "S01_maze_raw.fif", "S01", game="maze")
    oddball = _upload(
        _as_oddball(_session(12, 60)), "sub-S01_task-oddball_eeg.fif", "S01", game="auto",
        error_events="S 96", correct_events="S 1",
    )  # fmt: skip
    assert oddball.task == "oddball" and oddball.game == ""
    chosen = {"band": [1.0, 10.0], "classifier": "lr", "C_grid": [], "C": 1.0, "nelec": 16}
    decoder = _wait(
        job_create(
            kind="decoder",
            settings={"recordings": [maze.pk, oddball.pk], "n_splits": 3, **chosen},
        )
    )
    assert decoder.status == Job.Status.SUCCEEDED, decoder.message
    per_subject = decoder.result["within_game"]["per_subject"]["S01"]
    assert set(per_subject) == {"maze", "oddball"}
    assert {e["task"] for e in decoder.result["recordings"]} == {"maze", "oddball"}
    artifact = decoder.artifacts.get(name="decoder-S01-oddball.errp.npz")
    with artifact.file.open("rb") as handle, tempfile.NamedTemporaryFile(suffix=".npz") as out:
        out.write(handle.read())
        out.flush()
        loaded = load_model(out.name)
    preprocessing = loaded.metadata_["preprocessing"]
    assert preprocessing["l_freq"] == 1.0 and preprocessing["h_freq"] == 10.0
    assert loaded.get_settings().classifier == "lr"

    zeroshot = _wait(
        job_create(
            kind="zeroshot",
            settings={"recordings": [maze.pk, oddball.pk], "n_splits": 3, **chosen},
        )
    )
    assert zeroshot.status == Job.Status.SUCCEEDED, zeroshot.message
    matrix = zeroshot.result["zero_shot"]["matrix"]
    assert set(matrix) == {"maze", "oddball"}
    assert matrix["oddball"]["maze"]["n"] == 1


def test_copies_stored_before_fingerprints_are_found_when_a_job_starts(stored):
    """Recordings stored before uploads computed fingerprints get theirs when a job names
    them: the job on the two copies is refused, and the fields are filled."""
    from recordings.models import Recording

    copy = _copy_of(stored)
    Recording.objects.update(fingerprint="", signal_sketch={}, simulated=False, provenance={})
    with pytest.raises(SettingsError, match="same session"):
        job_create(kind="zeroshot", settings={"recordings": [stored.pk, copy.pk]})
    for row in Recording.objects.all():
        assert row.fingerprint and row.signal_sketch["values"]
        assert row.simulated is True and row.provenance["source"] == "file"


def test_the_fingerprint_command_backfills_and_names_the_copies(stored):
    from io import StringIO

    from django.core.management import call_command

    from recordings.models import Recording

    copy = _copy_of(stored)
    broken = _copy_of(stored, "1")
    Recording.objects.update(fingerprint="", signal_sketch={})
    Recording.objects.filter(pk=broken.pk).update(normalised="recordings/gone/normalised_raw.fif")
    out, err = StringIO(), StringIO()
    call_command("recording_fingerprints", stdout=out, stderr=err)
    assert "fingerprints computed: 2" in out.getvalue()
    assert f"unreadable (no fingerprint): {broken.pk}" in err.getvalue()
    assert f"recording {copy.pk} (S01_maze.zip) is a copy of recording {stored.pk}" in (
        out.getvalue()
    )
    assert "copies of a session stored: 1" in out.getvalue()
