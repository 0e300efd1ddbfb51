"""Staff pages of sessions: the list, the session page with its figures, BIDS export."""

import io
import json
import zipfile

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from recordings.models import Recording
from recordings.services import rig_create_token
from tests.platform.recordings.uploading import post_recording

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
    # timeline, averages, power spectrum, ErrP topography, raw signal
    assert html.count("<svg") == 5
    assert "error − correct" in html and "95 % confidence" in html
    for row in stored.report["channel_quality"]:
        assert f"<td>{row['channel']}</td>" in html
    assert 'id="scalp-figure"' in html and "Cz: " in html  # a channel's value on hover
    assert "dB re 1 µV²/Hz" in html and 'id="raw-next"' in html and 'id="raw-previous"' not in html


def test_a_channel_and_a_page_of_raw_signal_are_chosen_from_the_page(admin_client, stored):
    page = admin_client.get(f"/recordings/{stored.pk}/?channel=Pz&t=10").content.decode()
    assert "µV (Pz)" in page and '<option value="Pz" selected>' in page
    assert "Raw signal, 10.0–20.0 s" in page and 'id="raw-previous"' in page
    for query, problem in (
        ("channel=Nope", "no channel"),
        ("t=abc", "t must be a number"),
        ("t=-5", "t must be between"),
        ("t=99999", "t must be between"),
        ("t=nan", "t must be between"),
    ):
        response = admin_client.get(f"/recordings/{stored.pk}/?{query}")
        assert response.status_code == 400 and problem in response.content.decode(), query


def test_the_page_loads_the_figures_computed_at_upload_and_reads_only_its_page(
    admin_client, stored, monkeypatch
):
    """The averages, spectrum and topography of the whole recording were computed where the
    upload was read: the web process computes none of them, opens the file without loading
    it, and computes a chosen channel's average once."""
    import mne
    from django.core.cache import cache

    from recordings import analysis

    cache.clear()  # an earlier test may have viewed the same file under the same id
    calls = {"topography": 0, "erp": 0}
    opened = []
    real_topography, real_erp, real_read = (
        analysis.errp_topography, analysis.erp_with_bands, mne.io.read_raw_fif
    )  # fmt: skip

    def topography(raw):
        calls["topography"] += 1
        return real_topography(raw)

    def erp(raw, channel=None):
        calls["erp"] += 1
        return real_erp(raw, channel)

    def read(*args, **kwargs):
        opened.append(real_read(*args, **kwargs))
        return opened[-1]

    monkeypatch.setattr(analysis, "errp_topography", topography)
    monkeypatch.setattr(analysis, "erp_with_bands", erp)
    monkeypatch.setattr(mne.io, "read_raw_fif", read)
    first = admin_client.get(f"/recordings/{stored.pk}/?t=0").content.decode()
    second = admin_client.get(f"/recordings/{stored.pk}/?t=10").content.decode()
    assert "Raw signal, 0.0–10.0 s" in first and "Raw signal, 10.0–20.0 s" in second
    assert calls == {"topography": 0, "erp": 0}  # stored at upload; the pages read their 10 s
    assert stored.report["views"]["topography"]["points"]
    assert opened and not any(raw.preload for raw in opened)  # never loaded whole
    # the averages at another channel are computed for it; the topography is not
    assert "µV (Pz)" in admin_client.get(f"/recordings/{stored.pk}/?channel=Pz").content.decode()
    assert calls == {"topography": 0, "erp": 1}


def test_the_spectrum_read_a_few_channels_at_a_time_equals_the_spectrum_of_all(monkeypatch):
    from eeg.simulate import cohort, simulate_session
    from recordings import analysis

    raw = simulate_session(cohort(5)[0], "maze", 20, seed=3)
    monkeypatch.setattr(analysis, "SPECTRUM_CHANNELS_AT_ONCE", 64)
    whole = analysis.power_spectrum(raw, "Cz")
    monkeypatch.setattr(analysis, "SPECTRUM_CHANNELS_AT_ONCE", 3)
    assert analysis.power_spectrum(raw, "Cz") == whole


def test_the_session_views_say_what_they_show():
    from eeg.simulate import cohort, simulate_session
    from recordings import analysis

    raw = simulate_session(cohort(5)[0], "maze", 40, seed=8)
    erp = analysis.erp_with_bands(raw, "Cz")
    assert erp["channels"] == ["Cz"] and len(erp["error_ci_uv"]) == len(erp["times_ms"])
    assert all(v >= 0 for v in erp["error_ci_uv"])
    window = analysis.raw_window(raw, 1e9)  # past the end: the last page
    assert window["start_s"] == window["duration_s"] - window["span_s"]
    assert len(window["times"]) <= 800 and len(window["channels"]) == 16
    spectrum = analysis.power_spectrum(raw, "Fz")
    assert spectrum["channel"] == "Fz" and spectrum["freqs"][0] >= 1.0
    topo = analysis.errp_topography(raw)
    assert {p["name"] for p in topo["points"]} == set(raw.ch_names)
    assert all(p["x"] ** 2 + p["y"] ** 2 <= 1.0 for p in topo["points"])


def test_the_original_downloads_byte_for_byte(admin_client, stored, maze_fif):
    response = admin_client.get(f"/recordings/{stored.pk}/original")
    assert b"".join(response.streaming_content) == maze_fif.read_bytes()


def test_selected_sessions_export_as_an_eeg_bids_dataset(admin_client, stored, tmp_path):
    response = admin_client.post("/recordings/export-bids/", {"recording": [stored.pk]})
    assert response.status_code == 200
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    names = set(archive.namelist())
    assert "errp-lab-bids/dataset_description.json" in names
    assert "errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.edf" in names
    events = archive.read("errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_events.tsv").decode()
    assert events.count("sap/v1") == 24
    header = events.splitlines()[0].split("\t")
    assert {"trial_type", "value", "state", "action", "next_state", "outcome"} <= set(header)
    sidecar = json.loads(archive.read("errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.json"))
    assert sidecar["PowerLineFrequency"] == "n/a"  # not configured here: not guessed
    from errp.testing import bids_validator_command as validator_command

    if validator_command() is not None:  # the official validator (make test installs it)
        import subprocess

        archive.extractall(tmp_path)
        done = subprocess.run(
            [*validator_command(), str(tmp_path / "errp-lab-bids"), "--format", "json"],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        issues = json.loads(done.stdout)["issues"]["issues"]
        assert [i for i in issues if i["severity"] == "error"] == []


def test_the_line_frequency_and_reference_of_an_export_are_the_labs_settings(
    admin_client, stored, settings
):
    settings.RECORDINGS_LINE_FREQ_HZ = 60.0
    settings.RECORDINGS_EEG_REFERENCE = "linked mastoids"
    response = admin_client.post("/recordings/export-bids/", {"recording": [stored.pk]})
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    sidecar = json.loads(archive.read("errp-lab-bids/sub-S01/eeg/sub-S01_task-maze_run-1_eeg.json"))
    assert sidecar["PowerLineFrequency"] == 60.0 and sidecar["EEGReference"] == "linked mastoids"


def test_two_codes_that_bids_would_merge_stay_two_subjects_and_no_file_is_left(
    admin_client, client, stored, maze_fif, settings
):
    import json
    from pathlib import Path

    import mne

    raw = mne.io.read_raw_fif(maze_fif, preload=True, verbose="error")
    raw.info["description"] = "another person"  # other bytes: not a duplicate
    other = Path(settings.FILE_UPLOAD_TEMP_DIR) / "S-01_maze_raw.fif"
    raw.save(other, verbose="error", overwrite=True)
    response = post_recording(client, other, rig_create_token(name="bench")[1], subject="S-01")
    assert response.status_code == 201, response.content
    other.unlink()
    before = set(Path(settings.FILE_UPLOAD_TEMP_DIR).rglob("*"))
    ids = [stored.pk, response.json()["id"]]
    response = admin_client.post("/recordings/export-bids/", {"recording": ids})
    archive = zipfile.ZipFile(io.BytesIO(b"".join(response.streaming_content)))
    subjects = {n.split("/")[1] for n in archive.namelist() if n.count("/") >= 2 and "/sub-" in n}
    assert len(subjects) == 2 and "sub-S01" in subjects  # S01 and S-01 stay two people
    # the platform's own metadata is under sourcedata/, where BIDS validators leave it alone
    mapping = json.loads(archive.read("errp-lab-bids/sourcedata/errp-lab.json"))["subjects"]
    assert mapping["S01"] == "sub-S01" and mapping["S-01"] in subjects - {"sub-S01"}
    assert set(Path(settings.FILE_UPLOAD_TEMP_DIR).rglob("*")) == before  # nothing left


def test_exporting_nothing_is_a_clear_400(admin_client):
    response = admin_client.post("/recordings/export-bids/", {})
    assert response.status_code == 400 and b"select at least one" in response.content


def test_a_session_whose_stored_file_is_gone_still_shows_what_is_known(
    admin_client, stored, settings
):
    from pathlib import Path

    (Path(settings.MEDIA_ROOT) / stored.normalised.name).unlink()
    response = admin_client.get(f"/recordings/{stored.pk}/")
    assert response.status_code == 200
    page = response.content.decode()
    assert 'id="unreadable"' in page and "could not be read" in page
    assert stored.sha256 in page and "Channel quality" in page
