"""A lab's own data (issue 22): one session one recording, events mapped by the uploader, a
task, provenance as data, and the API reaching the data with a jobs-API token."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from recordings.models import Recording
from recordings.services import rig_create_token
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db


def _brainvision_zip(tmp: Path, raw, stem: str = "session") -> Path:
    from eeg.io import write_brainvision

    header = write_brainvision(tmp / f"{stem}.vhdr", raw)
    archive = tmp / f"{stem}.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in header.parent.glob(f"{stem}.*"):
            if path.suffix in (".vhdr", ".vmrk", ".eeg"):
                zf.write(path, path.name)
    return archive


def _edf(tmp: Path, raw, stem: str = "session") -> Path:
    from eeg.io import write_edf

    return write_edf(tmp / f"{stem}.edf", raw)


def _oddball(raw, tmp: Path, *, name: str = "sub-07_task-oddball_eeg.fif") -> Path:
    """The simulated session with its markers replaced by an oddball's own events: every
    error a 'target', every correct action a 'standard', plus a 'boundary' at the start."""
    import mne

    from eeg.io import saps_from_raw

    copy = raw.copy()
    saps = saps_from_raw(copy)
    onsets = [s.onset for s in saps] + [0.01]
    descriptions = ["target" if s.is_error else "standard" for s in saps] + ["boundary"]
    copy.set_annotations(mne.Annotations(onsets, [0.0] * len(onsets), descriptions))
    copy.info["description"] = "an oddball recorded by another lab"
    path = tmp / name
    copy.save(path, verbose="error", overwrite=True)
    return path


@pytest.fixture(scope="module")
def other_raw():
    """Another simulated session (another seed) of the maze session's subject: the oddball
    tests' signals, so that they are not a copy of the maze session."""
    from eeg.simulate import cohort, simulate_session

    return simulate_session(cohort(5)[0], "maze", 24, seed=5, pause=2.0)


# --------------------------------------------------------------------- one session, one recording
@pytest.mark.parametrize("second", [_brainvision_zip, _edf], ids=["brainvision", "edf"])
def test_the_same_session_in_another_format_is_refused_naming_the_first(
    client, tmp_path, maze_fif, maze_raw, second
):
    token = rig_create_token(name="bench")[1]
    first = post_recording(client, maze_fif, token)
    assert first.status_code == 201, first.json()
    again = post_recording(client, second(tmp_path, maze_raw), token)
    assert again.status_code == 409, again.json()
    body = again.json()
    assert body["error"] == "duplicate"
    assert body["recording"] == first.json()["id"]
    assert body["recording_url"] == f"/recordings/{first.json()['id']}/"
    assert "this session was uploaded before" in body["message"]
    assert "S01_maze_raw.fif" in body["message"]
    assert Recording.objects.count() == 1


def test_brainvision_first_then_fif_is_refused_too(client, tmp_path, maze_fif, maze_raw):
    token = rig_create_token(name="bench")[1]
    first = post_recording(client, _brainvision_zip(tmp_path, maze_raw), token)
    assert first.status_code == 201, first.json()
    again = post_recording(client, maze_fif, token)
    assert again.status_code == 409
    assert again.json()["recording"] == first.json()["id"]


def test_another_rigs_copy_of_a_session_names_no_recording(client, tmp_path, maze_fif, maze_raw):
    first = post_recording(client, maze_fif, rig_create_token(name="bench-1")[1]).json()
    again = post_recording(
        client, _brainvision_zip(tmp_path, maze_raw), rig_create_token(name="bench-2")[1]
    )
    assert again.status_code == 409
    assert "recording" not in again.json() and "recording_url" not in again.json()
    assert "by another rig" in again.json()["message"]
    assert f"recording {first['id']}" not in again.content.decode()


def test_another_session_of_the_same_montage_is_not_a_copy(client, tmp_path, maze_fif, maze_raw):
    """Same subject, game, length and montage; other signals (another seed): stored."""
    from eeg.simulate import cohort, simulate_session

    token = rig_create_token(name="bench")[1]
    assert post_recording(client, maze_fif, token).status_code == 201
    other = simulate_session(cohort(5)[0], "maze", 24, seed=4, pause=2.0)
    path = tmp_path / "S01_maze_again_raw.fif"
    other.save(path, verbose="error")
    response = post_recording(client, path, token)
    assert response.status_code == 201, response.json()
    a, b = Recording.objects.order_by("pk")
    assert a.fingerprint == b.fingerprint  # same montage and rate: compared by the sketch


def test_same_signals_with_other_events_are_another_recording(client, tmp_path, maze_raw):
    """The sketch holds the events too: the same data with markers elsewhere is not a copy
    (the same onsets under other names are: one session, described twice)."""
    import mne

    token = rig_create_token(name="bench")[1]
    first = maze_raw.copy()
    first.save(tmp_path / "a_raw.fif", verbose="error")
    assert post_recording(client, tmp_path / "a_raw.fif", token).status_code == 201
    second = maze_raw.copy()
    ann = second.annotations
    keep = len(ann) // 2  # half the markers, shifted by 0.3 s
    second.set_annotations(
        mne.Annotations(ann.onset[:keep] + 0.3, ann.duration[:keep], ann.description[:keep])
    )
    second.save(tmp_path / "b_raw.fif", verbose="error")
    response = post_recording(client, tmp_path / "b_raw.fif", token)
    assert response.status_code == 201, response.json()


# ------------------------------------------------------------------------- events of any dataset
def test_a_file_without_errp_markers_lists_its_events_and_asks_for_the_mapping(
    client, tmp_path, other_raw
):
    maze_raw = other_raw
    path = _oddball(maze_raw, tmp_path)
    response = post_recording(client, path, rig_create_token(name="bench")[1], game="")
    assert response.status_code == 400
    body = response.json()
    assert body["error"] == "no_markers" and body["field"] == "error_events"
    n_errors = sum(1 for d in maze_raw.annotations.description if "o=correct" not in d)
    assert body["events"]["target"] == n_errors
    assert body["events"]["boundary"] == 1
    assert "'target' x" in body["message"] and "error_events" in body["message"]
    assert Recording.objects.count() == 0


def test_a_mapped_recording_is_stored_with_its_mapping_and_task(client, tmp_path, other_raw):
    maze_raw = other_raw
    path = _oddball(maze_raw, tmp_path)
    response = post_recording(
        client, path, rig_create_token(name="bench")[1], game="",
        error_events="target", correct_events="stand*", task="oddball",
    )  # fmt: skip
    assert response.status_code == 201, response.json()
    body = response.json()
    assert body["task"] == "oddball" and body["game"] is None
    assert body["event_mapping"] == {"error": ["target"], "correct": ["stand*"]}
    recording = Recording.objects.get()
    assert recording.task == "oddball" and recording.game == ""
    assert recording.n_markers == len(maze_raw.annotations)  # the boundary is neither class
    errors = sum(1 for d in maze_raw.annotations.description if "o=correct" not in d)
    assert recording.error_fraction == pytest.approx(errors / recording.n_markers)
    assert recording.simulated is False
    assert recording.provenance["description"] == "an oddball recorded by another lab"


def test_the_task_defaults_to_the_bids_name_of_the_file(client, tmp_path, maze_raw):
    path = _oddball(maze_raw, tmp_path, name="sub-07_task-flanker_eeg.fif")
    response = post_recording(
        client, path, rig_create_token(name="bench")[1], game="",
        error_events="target", correct_events="standard",
    )  # fmt: skip
    assert response.status_code == 201, response.json()
    assert response.json()["task"] == "flanker"


@pytest.mark.parametrize(
    ("fields", "field", "names"),
    [
        ({"error_events": "tarrget", "correct_events": "standard"}, "error_events", "'tarrget'"),
        ({"error_events": "target", "correct_events": "S 1*"}, "correct_events", "'S 1*'"),
        ({"error_events": "t*", "correct_events": "*et"}, "error_events", "'target'"),
        ({"error_events": "target,standard", "correct_events": "stand*"}, "error_events",
         "'standard'"),
        ({"error_events": "target", "correct_events": "boundary"}, "correct_events",
         "'boundary'"),
        ({"error_events": "target"}, "correct_events", "correct_events"),
        ({"correct_events": "standard"}, "error_events", "error_events"),
        ({"error_events": " , ", "correct_events": "standard"}, "error_events", "no event code"),
        ({"error_events": "target", "correct_events": "standard", "task": "../etc"}, "task",
         "'../etc'"),
        ({"error_events": "target", "correct_events": "standard", "game": "maze"}, "game",
         "task"),
        ({"task": "oddball"}, "task", "error_events"),
        ({"error_events": "tar\x00get", "correct_events": "standard"}, "error_events",
         "control character"),
        ({"error_events": "target," * 200, "correct_events": "standard"}, "error_events",
         "longer than 1000"),
        ({"error_events": ",".join(f"e{i}" for i in range(101)), "correct_events": "standard"},
         "error_events", "at most 100"),
        ({"error_events": "target", "correct_events": "standard", "task": "x" * 65}, "task",
         "1-64"),
    ],
    ids=["unknown", "unknown-glob", "overlap-globs", "overlap-codes", "no-epochs",
         "no-correct", "no-error", "empty", "bad-task", "game-and-mapping", "task-alone",
         "nul", "overlong", "too-many-codes", "long-task"],
)  # fmt: skip
def test_a_bad_mapping_gets_a_clear_error_naming_the_event(
    client, tmp_path, other_raw, fields, field, names
):
    maze_raw = other_raw
    """An unknown event, overlapping classes, a class with no epochs (the 'boundary' lies
    0.01 s into the data, before the baseline can start), half a mapping, a bad task."""
    path = _oddball(maze_raw, tmp_path)
    response = post_recording(
        client, path, rig_create_token(name="bench")[1], **{"game": "", **fields}
    )
    assert response.status_code == 400, response.json()
    body = response.json()
    assert body["field"] == field, body
    assert names in body["message"], body
    assert Recording.objects.count() == 0


def test_a_mapping_for_errp_lab_markers_is_refused(client, maze_fif):
    response = post_recording(
        client, maze_fif, rig_create_token(name="bench")[1], game="",
        error_events="target", correct_events="standard",
    )  # fmt: skip
    assert response.status_code == 400
    assert "sap/v1" in response.json()["message"]


def test_project_markers_keep_working_as_before(client, maze_fif):
    response = post_recording(client, maze_fif, rig_create_token(name="bench")[1])
    assert response.status_code == 201
    body = response.json()
    assert body["game"] == "maze" and body["task"] == "maze" and body["event_mapping"] is None


# ------------------------------------------------------------------------- provenance as data
def test_a_simulated_fif_says_so_and_its_simulator(client, maze_fif):
    body = post_recording(client, maze_fif, rig_create_token(name="bench")[1]).json()
    assert body["simulated"] is True
    assert body["provenance"]["source"] == "file"
    simulator = body["provenance"]["simulator"]
    assert simulator["subject"] == "S01" and isinstance(simulator["seed"], int)


def test_a_brainvision_copy_is_simulated_when_the_uploader_says_so(client, tmp_path, maze_raw):
    token = rig_create_token(name="bench")[1]
    unsaid = post_recording(client, _edf(tmp_path, maze_raw), token)
    assert unsaid.status_code == 201 and unsaid.json()["simulated"] is False
    Recording.objects.all().delete()
    said = post_recording(client, _brainvision_zip(tmp_path, maze_raw), token, simulated="true")
    assert said.status_code == 201, said.json()
    assert said.json()["simulated"] is True
    assert said.json()["provenance"]["source"] == "uploader"


@pytest.mark.parametrize("value", ["maybe", "2", "truee"])
def test_simulated_must_be_true_or_false(client, maze_fif, value):
    response = post_recording(client, maze_fif, rig_create_token(name="bench")[1], simulated=value)
    assert response.status_code == 400 and response.json()["field"] == "simulated"


def test_a_simulated_file_said_not_simulated_is_refused(client, maze_fif):
    response = post_recording(
        client, maze_fif, rig_create_token(name="bench")[1], simulated="false"
    )
    assert response.status_code == 400
    assert response.json()["field"] == "simulated"
    assert "simulator" in response.json()["message"]


# ----------------------------------------------------------------- the API reaches the data
def _jobs_token(user) -> str:
    from jobs.services import api_token_create

    return api_token_create(user=user, name="notebook")[1]


def _get(client, url: str, token: str | None, **query):
    headers = {"HTTP_AUTHORIZATION": f"Token {token}"} if token else {}
    return client.get(url, query, **headers)


@pytest.fixture
def two_rigs(client, tmp_path, maze_fif, other_raw):
    """Rig A's simulated maze FIF and rig B's oddball: ``(token_a, id_a, token_b, id_b)``."""
    token_a = rig_create_token(name="rig-a")[1]
    token_b = rig_create_token(name="rig-b")[1]
    a = post_recording(client, maze_fif, token_a)
    b = post_recording(
        client, _oddball(other_raw, tmp_path), token_b, game="", subject="S02",
        error_events="target", correct_events="standard", task="oddball",
    )  # fmt: skip
    assert a.status_code == 201 and b.status_code == 201, (a.json(), b.json())
    return token_a, a.json()["id"], token_b, b.json()["id"]


def test_a_jobs_token_lists_filters_reads_and_downloads_recordings(
    client, two_rigs, admin_user, maze_fif
):
    _, id_a, _, id_b = two_rigs
    token = _jobs_token(admin_user)
    listed = _get(client, "/api/recordings/", token)
    assert listed.status_code == 200
    assert {r["id"] for r in listed.json()["recordings"]} == {id_a, id_b}
    for query, expected in (
        ({"subject": "S02"}, {id_b}),
        ({"task": "oddball"}, {id_b}),
        ({"task": "maze"}, {id_a}),
        ({"format": "fif"}, {id_a, id_b}),
        ({"format": "edf"}, set()),
        ({"subject": "S01", "task": "oddball"}, set()),
    ):
        response = _get(client, "/api/recordings/", token, **query)
        assert response.status_code == 200, response.json()
        assert {r["id"] for r in response.json()["recordings"]} == expected, query
    item = _get(client, f"/api/recordings/{id_a}/", token)
    assert item.status_code == 200 and item.json()["simulated"] is True
    download = _get(client, f"/api/recordings/{id_a}/file", token)
    assert download.status_code == 200
    assert b"".join(download.streaming_content) == maze_fif.read_bytes()


@pytest.mark.parametrize(
    ("query", "field"),
    [
        ({"id": "1"}, "id"),
        ({"rig": "rig-a"}, "rig"),
        ({"format": "../fif"}, "format"),
        ({"subject": "S01/../S02"}, "subject"),
        ({"task": "odd ball"}, "task"),
        ({"limit": "0"}, "limit"),
        ({"limit": "9999"}, "limit"),
    ],
)
def test_bad_list_filters_are_refused_naming_the_parameter(client, admin_user, query, field):
    response = _get(client, "/api/recordings/", _jobs_token(admin_user), **query)
    assert response.status_code == 400
    assert response.json()["field"] == field


def test_a_jobs_token_does_not_upload(client, admin_user, maze_fif):
    response = post_recording(client, maze_fif, _jobs_token(admin_user))
    assert response.status_code == 403 and response.json()["error"] == "read_only"
    assert Recording.objects.count() == 0


def test_a_rig_token_never_reaches_another_rigs_recordings(client, two_rigs):
    token_a, id_a, token_b, id_b = two_rigs
    mine = _get(client, "/api/recordings/", token_b)
    assert [r["id"] for r in mine.json()["recordings"]] == [id_b]
    for token, other in ((token_b, id_a), (token_a, id_b)):
        for url in (
            f"/api/recordings/{other}/",
            f"/api/recordings/{other}/file",
            f"/api/recordings/0{other}/",  # the same id, zero-padded
            f"/api/recordings/0{other}/file",
        ):
            response = _get(client, url, token)
            assert response.status_code == 404, url
            assert response.content.count(b"sha256") == 0
    # the id in the query, filters that would name the other's recording: nothing leaks
    by_query = _get(client, "/api/recordings/", token_b, id=str(id_a))
    assert by_query.status_code == 400
    by_subject = _get(client, "/api/recordings/", token_b, subject="S01")
    assert by_subject.json()["recordings"] == []
    # path tricks: none resolves to the other's recording
    for url in (
        f"/api/recordings/{id_b}/../{id_a}/",
        f"/api/recordings/{id_b}/file/../../{id_a}/file",
        f"/api/recordings/{id_a}%2F",
        f"/api/recordings//{id_a}/",
        f"/api/recordings/{id_b}/?recording={id_a}",
    ):
        response = _get(client, url, token_b)
        body = response.content
        assert response.status_code in (200, 404), url
        assert f'"id": {id_a}'.encode() not in body and b"S01_maze_raw.fif" not in body, url


@pytest.mark.parametrize(
    "header",
    ["Token nope", "Token errpj_made-up", "Bearer", "Basic YWRtaW46YWRtaW4=", "Token  "],
)
def test_no_valid_token_reads_nothing(client, two_rigs, header):
    _, id_a, _, _ = two_rigs
    for url in ("/api/recordings/", f"/api/recordings/{id_a}/", f"/api/recordings/{id_a}/file"):
        response = client.get(url, HTTP_AUTHORIZATION=header)
        assert response.status_code == 401, (header, url)


def test_a_revoked_or_demoted_jobs_token_reads_nothing(client, two_rigs, admin_user):
    from jobs.models import ApiToken

    _, id_a, _, _ = two_rigs
    token = _jobs_token(admin_user)
    assert _get(client, f"/api/recordings/{id_a}/", token).status_code == 200
    admin_user.is_staff = False
    admin_user.save()
    assert _get(client, f"/api/recordings/{id_a}/", token).status_code == 401
    admin_user.is_staff = True
    admin_user.save()
    ApiToken.objects.update(active=False)
    assert _get(client, f"/api/recordings/{id_a}/file", token).status_code == 401


def test_an_unknown_event_is_named_with_the_files_events_and_counts(client, tmp_path, other_raw):
    response = post_recording(
        client, _oddball(other_raw, tmp_path), rig_create_token(name="bench")[1], game="",
        error_events="targets", correct_events="standard",
    )  # fmt: skip
    body = response.json()
    assert response.status_code == 400 and body["error"] == "bad_mapping"
    assert body["message"].startswith("sub-07_task-oddball_eeg.fif: error event 'targets'")
    errors = sum(1 for d in other_raw.annotations.description if "o=correct" not in d)
    assert f"'target' x {errors}" in body["message"] and "'boundary' x 1" in body["message"]


def test_a_mapped_brainvision_session_is_stored_once_in_any_format(client, tmp_path, other_raw):
    """A dataset's own events through BrainVision (MNE names them 'Comment/target'): the
    mapping matches them by name; its FIF copy is then refused as the same session."""
    import mne

    fif = _oddball(other_raw, tmp_path)
    raw = mne.io.read_raw_fif(fif, preload=True, verbose="error")
    token = rig_create_token(name="bench")[1]
    mapping = {"error_events": "target", "correct_events": "standard", "task": "oddball"}
    first = post_recording(client, _brainvision_zip(tmp_path, raw), token, game="", **mapping)
    assert first.status_code == 201, first.json()
    assert first.json()["n_markers"] == len(other_raw.annotations)
    again = post_recording(client, fif, token, game="", **mapping)
    assert again.status_code == 409, again.json()
    assert again.json()["recording"] == first.json()["id"]
