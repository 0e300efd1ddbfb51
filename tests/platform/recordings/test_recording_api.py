"""The rig API stores a session completely or not at all, and says why it refused one."""

import hashlib
from pathlib import Path

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.core.management import call_command
from django.test import Client

from recordings.models import Recording, Rig
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db


def _token(name: str = "bench-1", capsys=None) -> str:
    from recordings.services import rig_create_token

    return rig_create_token(name=name)[1]


def _stored_files(settings) -> list[Path]:
    root = Path(settings.MEDIA_ROOT) / "recordings"
    return [p for p in root.rglob("*") if p.is_file()] if root.exists() else []


def test_rig_token_command_prints_a_token_stored_only_as_a_hash(capsys):
    call_command("rig_token", "bench-2")
    token = capsys.readouterr().out.strip()
    rig = Rig.objects.get(name="bench-2")
    assert len(token) >= 40 and token not in rig.token_hash
    assert rig.token_hash == hashlib.sha256(token.encode()).hexdigest()


def test_a_rig_token_never_starts_with_a_dash(monkeypatch):
    """``errp upload --token -abc`` would read the token as an option."""
    import secrets

    from recordings import services

    drawn = iter(["-dashed-first", "plain-second"])
    monkeypatch.setattr(secrets, "token_urlsafe", lambda n: next(drawn))
    assert services.rig_create_token(name="dash")[1] == "plain-second"


def test_a_rig_uploads_a_session_and_its_original_bytes_are_kept(client, maze_fif, settings):
    response = post_recording(client, maze_fif, _token())
    assert response.status_code == 201, response.content
    body = response.json()
    assert body["subject"] == "S01" and body["game"] == "maze" and body["rig"] == "bench-1"
    assert body["n_markers"] == 24 and body["sfreq"] == 125.0 and body["n_channels"] == 16
    recording = Recording.objects.get(pk=body["id"])
    original = Path(settings.MEDIA_ROOT) / recording.original.name
    assert original.read_bytes() == maze_fif.read_bytes()
    assert recording.sha256 == hashlib.sha256(maze_fif.read_bytes()).hexdigest()
    assert 0 < recording.error_fraction < 0.6
    import mne

    normalised = mne.io.read_raw_fif(
        Path(settings.MEDIA_ROOT) / recording.normalised.name, verbose="error"
    )
    assert len(normalised.annotations) == 24


def test_the_same_file_twice_is_recognised_not_duplicated(client, maze_fif):
    token = _token()
    first = post_recording(client, maze_fif, token).json()
    again = post_recording(client, maze_fif, token, name="renamed.fif")
    assert again.status_code == 409
    assert again.json() == {
        "error": "duplicate",
        "field": "file",
        "detail": f"this file was uploaded before (recording {first['id']})",
        "message": f"this file was uploaded before (recording {first['id']})",
        "recording": first["id"],
        "recording_url": f"/recordings/{first['id']}/",
    }
    assert Recording.objects.count() == 1


def test_another_rigs_file_is_a_duplicate_that_names_no_recording(client, maze_fif):
    first = post_recording(client, maze_fif, _token("bench-1")).json()
    again = post_recording(client, maze_fif, _token("bench-2"))
    assert again.status_code == 409
    body = again.json()
    assert body == {
        "error": "duplicate",
        "field": "file",
        "detail": "this file was uploaded before (by another rig)",
        "message": "this file was uploaded before (by another rig)",
    }
    assert str(first["id"]) not in again.content.decode()
    assert Recording.objects.count() == 1


def test_stored_names_never_come_from_the_client(client, maze_fif, settings):
    response = post_recording(client, maze_fif, _token(), name="../../../etc/evil_raw.fif")
    assert response.status_code == 201
    recording = Recording.objects.get()
    assert recording.original_name == "evil_raw.fif"
    assert recording.original.name.startswith("recordings/") and ".." not in recording.original.name
    assert Path(recording.original.name).name == "original.fif"


def test_callers_without_a_valid_token_are_refused(client, maze_fif):
    assert post_recording(client, maze_fif, None).status_code == 401
    assert post_recording(client, maze_fif, "not-a-token").status_code == 401
    assert Recording.objects.count() == 0


def test_a_rig_reads_only_its_own_recordings(client, maze_fif):
    mine, other = _token("bench-1"), _token("bench-9")
    recording_id = post_recording(client, maze_fif, mine).json()["id"]
    own = client.get(f"/api/recordings/{recording_id}/", HTTP_AUTHORIZATION=f"Token {mine}")
    assert own.status_code == 200
    theirs = client.get(f"/api/recordings/{recording_id}/", HTTP_AUTHORIZATION=f"Token {other}")
    assert theirs.status_code == 404
    listing = client.get("/api/recordings/", HTTP_AUTHORIZATION=f"Token {other}").json()
    assert listing == {"recordings": []}


def test_staff_sessions_must_send_the_csrf_token(maze_fif, admin_user):
    client = Client(enforce_csrf_checks=True)
    client.force_login(admin_user)
    assert post_recording(client, maze_fif, None).status_code == 403
    assert Recording.objects.count() == 0


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


@pytest.fixture
def truncated_fif(tmp_path, maze_fif):
    data = maze_fif.read_bytes()
    return _write(tmp_path, "cut_raw.fif", data[: len(data) // 2])


@pytest.fixture
def unmarked_fif(tmp_path, maze_raw):
    raw = maze_raw.copy().set_annotations(None)
    path = tmp_path / "plain_raw.fif"
    raw.save(path, verbose="error")
    return path


@pytest.fixture
def renamed_channels_fif(tmp_path, maze_raw):
    raw = maze_raw.copy()
    raw.rename_channels({name: f"X{i}" for i, name in enumerate(raw.ch_names)})
    raw.set_montage(None)
    path = tmp_path / "odd_raw.fif"
    raw.save(path, verbose="error")
    return path


@pytest.mark.parametrize(
    ("make", "fields", "status", "code", "words"),
    [
        (
            lambda t, f, r: _write(t, "notes_raw.fif", b"these are my notes, not EEG\n" * 40),
            {},
            400,
            None,
            "FIF",
        ),
        (lambda t, f, r: _write(t, "notes.txt", b"hello"), {}, 400, "unsupported_format", ".txt"),
        ("truncated_fif", {}, 400, None, ""),
        ("unmarked_fif", {}, 400, "no_markers", "no ErrP Lab sap/v1 marker"),
        ("renamed_channels_fif", {}, 400, "unknown_channels", "X0"),
        (lambda t, f, r: f, {"sfreq": "250"}, 400, "sfreq_mismatch", "125 Hz"),
        (lambda t, f, r: f, {"game": "catch"}, 400, "game_mismatch", "markers are from maze"),
        (lambda t, f, r: f, {"subject": "Jane Doe"}, 400, "bad_field", "pseudonymous"),
        (lambda t, f, r: f, {"game": "pong"}, 400, "bad_field", "game must be one of"),
    ],
    ids=[
        "not-eeg",
        "not-a-recording-suffix",
        "truncated",
        "no-markers",
        "unknown-channels",
        "sfreq-mismatch",
        "game-mismatch",
        "bad-subject",
        "bad-game",
    ],
)
def test_bad_uploads_get_a_clear_4xx_and_nothing_is_stored(
    request, client, tmp_path, maze_fif, maze_raw, settings, make, fields, status, code, words
):
    path = (
        request.getfixturevalue(make)
        if isinstance(make, str)
        else make(tmp_path, maze_fif, maze_raw)
    )
    response = post_recording(client, path, _token(), **fields)
    assert response.status_code == status, response.content
    body = response.json()
    assert set(body) >= {"error", "field", "message"}
    if code:
        assert body["error"] == code
    else:
        assert body["error"] in {"not_eeg", "invalid_recording"}
    assert words in body["message"]
    assert ".staging" not in body["message"] and str(settings.MEDIA_ROOT) not in body["message"]
    assert Recording.objects.count() == 0
    assert _stored_files(settings) == []


def test_a_file_over_the_size_limit_is_refused_while_streaming(client, maze_fif, settings):
    settings.RECORDINGS_MAX_UPLOAD_BYTES = 10_000
    response = post_recording(client, maze_fif, _token())
    assert response.status_code == 413
    assert response.json()["error"] == "too_large"
    assert Recording.objects.count() == 0


def test_without_a_game_the_markers_say_which_game_was_played(client, maze_fif):
    token = _token()
    auto = post_recording(client, maze_fif, token, game="auto")
    assert auto.status_code == 201 and auto.json()["game"] == "maze"
    Recording.objects.all().delete()
    data = {"subject": "S01", "file": SimpleUploadedFile("x_raw.fif", maze_fif.read_bytes())}
    omitted = client.post("/api/recordings/", data, HTTP_AUTHORIZATION=f"Token {token}")
    assert omitted.status_code == 201 and omitted.json()["game"] == "maze"
    Recording.objects.all().delete()
    wrong = post_recording(client, maze_fif, token, game="catch")
    assert wrong.status_code == 400 and wrong.json()["error"] == "game_mismatch"
    bogus = post_recording(client, maze_fif, token, game="chess")
    assert bogus.status_code == 400 and "'auto'" in bogus.json()["message"]


def test_edf_without_a_date_is_not_said_to_be_recorded_in_1985():
    from datetime import UTC, datetime

    from recordings.services import _known_date

    unknown = datetime(1985, 1, 1, tzinfo=UTC)
    assert _known_date(unknown, "edf") is None and _known_date(unknown, "bdf") is None
    assert _known_date(unknown, "fif") == unknown  # only EDF's placeholder is a placeholder
    real = datetime(2026, 5, 4, 10, 30, tzinfo=UTC)
    assert _known_date(real, "edf") == real
    assert _known_date(datetime(1970, 1, 1, tzinfo=UTC), "fif") is None
    assert _known_date(None, "edf") is None
