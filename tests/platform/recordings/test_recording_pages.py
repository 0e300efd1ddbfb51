"""Staff pages of sessions: the list, the session page with its figures, BIDS export."""

import io
import zipfile

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from recordings.models import Recording
from recordings.services import rig_create_token

pytestmark = pytest.mark.django_db


@pytest.fixture
def stored(client, maze_fif):
    token = rig_create_token(name="bench")[1]
    upload = SimpleUploadedFile(maze_fif.name, maze_fif.read_bytes())
    response = client.post(
        "/api/recordings/",
        {"file": upload, "subject": "S01", "game": "maze"},
        HTTP_AUTHORIZATION=f"Token {token}",
    )
    assert response.status_code == 201
    return Recording.objects.get(pk=response.json()["id"])


@pytest.mark.parametrize(
    "url", ["/recordings/", "/recordings/upload/", "/recordings/{id}/", "/recordings/{id}/original"]
)
def test_session_pages_need_staff(client, django_user_model, stored, url):
    url = url.format(id=stored.pk)
    assert client.get(url).status_code == 302
    django_user_model.objects.create_user("someone", password="a-long-passphrase")
    client.login(username="someone", password="a-long-passphrase")
    assert client.get(url).status_code == 302


def test_the_session_page_shows_metadata_timeline_erp_and_channel_quality(admin_client, stored):
    html = admin_client.get(f"/recordings/{stored.pk}/").content.decode()
    assert stored.sha256 in html and "S01" in html and "24 SAPs" in html
    assert html.count("<svg") == 2  # marker timeline + error-minus-correct average
    assert "error − correct" in html
    for row in stored.report["channel_quality"]:
        assert f"<td>{row['channel']}</td>" in html


def test_the_original_downloads_byte_for_byte(admin_client, stored, maze_fif):
    response = admin_client.get(f"/recordings/{stored.pk}/original")
    assert b"".join(response.streaming_content) == maze_fif.read_bytes()


def test_selected_sessions_export_as_an_eeg_bids_dataset(admin_client, stored):
    response = admin_client.post("/recordings/export-bids/", {"recording": [stored.pk]})
    assert response.status_code == 200
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    names = set(archive.namelist())
    assert "errp-lab-bids/dataset_description.json" in names
    assert "errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.edf" in names
    events = archive.read("errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_events.tsv").decode()
    assert events.count("sap/v1") == 24


def test_exporting_nothing_is_a_clear_400(admin_client):
    response = admin_client.post("/recordings/export-bids/", {})
    assert response.status_code == 400 and b"select at least one" in response.content
