"""The staff pages show where a recording comes from and what task it belongs to, and the
upload page asks for the mapping of a dataset's own events (issue 22)."""

from __future__ import annotations

import pytest

from recordings.services import rig_create_token
from tests.platform.recordings.test_recording_sessions import _oddball
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db


@pytest.fixture
def two(client, tmp_path, maze_fif):
    from eeg.simulate import cohort, simulate_session

    token = rig_create_token(name="bench")[1]
    maze = post_recording(client, maze_fif, token).json()
    other = simulate_session(cohort(5)[1], "maze", 24, seed=8, pause=2.0)
    odd = post_recording(
        client, _oddball(other, tmp_path), token, game="", subject="S02",
        error_events="target", correct_events="standard", task="oddball",
    )  # fmt: skip
    assert odd.status_code == 201, odd.json()
    return maze, odd.json()


def test_the_list_shows_task_and_source_and_filters_by_them(admin_client, two):
    maze, odd = two
    page = admin_client.get("/recordings/").content.decode()
    assert "simulated" in page and "recorded" in page
    assert "oddball" in page and "(mapped)" in page
    only = admin_client.get("/recordings/?task=oddball").content.decode()
    assert f'value="{odd["id"]}"' in only and f'value="{maze["id"]}"' not in only
    games = admin_client.get("/recordings/?game=maze").content.decode()
    assert f'value="{maze["id"]}"' in games and f'value="{odd["id"]}"' not in games
    edf = admin_client.get("/recordings/?format=edf").content.decode()
    assert "No sessions yet." in edf


@pytest.mark.parametrize(
    "query", ["?format=../../etc", "?format=exe", "?game=pong", "?game=%3Cscript%3E"]
)
def test_a_filter_that_cannot_be_used_is_a_400(admin_client, query):
    response = admin_client.get(f"/recordings/{query}")
    assert response.status_code == 400
    assert b"<script>" not in response.content


def test_an_unknown_task_filter_names_nothing(admin_client, two):
    page = admin_client.get("/recordings/?task=%3Cb%3Ex").content.decode()
    assert "<b>x" not in page
    assert 'value="oddball"' in page


def test_a_mapped_recordings_session_page_opens(admin_client, two):
    _, odd = two
    response = admin_client.get(f"/recordings/{odd['id']}/")
    assert response.status_code == 200


def test_the_upload_page_asks_for_the_mapping_of_other_events(admin_client):
    page = admin_client.get("/recordings/upload/").content.decode()
    for name in ("error_events", "correct_events", "task", "simulated"):
        assert f'name="{name}"' in page, name


def test_a_mapped_recording_exports_as_bids_under_its_task(admin_client, two):
    import io
    import zipfile

    maze, odd = two
    response = admin_client.post(
        "/recordings/export-bids/", {"recording": [str(maze["id"]), str(odd["id"])]}
    )
    assert response.status_code == 200
    names = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content))).namelist()
    assert any("task-oddball" in n for n in names), names
    assert any("task-maze" in n for n in names), names
