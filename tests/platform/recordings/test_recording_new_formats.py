"""EEGLAB (.set alone, or zipped with its .fdt), GDF and BioSemi BDF uploads: read in the
confined reader child (the partner in the jail's folder, nothing outside), stored with the
dataset's event mapping; hostile variants refused with the reader's own sentence."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from eeg.io.references import REFERENCE_OUTSIDE
from recordings.services import rig_create_token
from tests.eeg.external_files import (
    events,
    oddball,
    signals,
    write_bdf,
    write_eeglab,
    write_gdf,
)
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db

SFREQ = 256
MAPPING = {"game": "", "error_events": "96", "correct_events": "1", "task": "oddball"}


def _zip(path: Path, *members: Path, names: list[str] | None = None) -> Path:
    archive = path.with_suffix(".zip")
    with zipfile.ZipFile(archive, "w") as zf:
        for i, member in enumerate(members):
            zf.write(member, names[i] if names else member.name)
    return archive


def _set_with_fdt(folder: Path, **kw) -> Path:
    data, names, evts = oddball(SFREQ, n_events=40, seed=3, codes=(96, 1))
    return write_eeglab(folder / "sub-02_task-oddball_eeg.set", data, SFREQ, names, evts, **kw)


def _upload_set_zip(tmp_path):
    path = _set_with_fdt(tmp_path)
    return _zip(path, path, path.with_suffix(".fdt"))


def _upload_single_set(tmp_path):
    data, names, evts = oddball(SFREQ, n_events=40, seed=4, codes=(96, 1))
    return write_eeglab(tmp_path / "single.set", data, SFREQ, names, evts, fdt=False)


def _upload_gdf(tmp_path):
    data, names, evts = oddball(SFREQ, n_events=40, seed=5, codes=(96, 1))
    return write_gdf(tmp_path / "s.gdf", data, SFREQ, names, evts)


def _upload_bdf(tmp_path):
    data, names, evts = oddball(SFREQ, n_events=40, seed=6, codes=(96, 1))
    return write_bdf(tmp_path / "s.bdf", data, SFREQ, names, evts)


@pytest.mark.parametrize(
    ("build", "file_format"),
    [
        (_upload_set_zip, "eeglab"),
        (_upload_single_set, "eeglab"),
        (_upload_gdf, "gdf"),
        (_upload_bdf, "bdf"),
    ],
)
def test_a_recording_of_another_lab_is_stored_with_its_mapping(client, tmp_path, build,
                                                               file_format):  # fmt: skip
    from recordings.models import Recording

    path = build(tmp_path)
    response = post_recording(client, path, rig_create_token(name="bench")[1], **MAPPING)
    assert response.status_code == 201, response.json()
    recording = Recording.objects.get()
    assert recording.file_format == file_format
    assert recording.task == "oddball" and recording.n_markers == 40
    assert 0 < recording.error_fraction < 1


@pytest.mark.parametrize("name", ["../x.fdt", "/etc/passwd", "sub/x.fdt"])
def test_a_set_whose_data_field_points_outside_its_zip_is_refused(client, tmp_path, name):
    path = _set_with_fdt(tmp_path, data_field=name)
    response = post_recording(
        client, _zip(path, path, path.with_suffix(".fdt")), rig_create_token(name="b")[1],
        **MAPPING,
    )  # fmt: skip
    assert response.status_code == 400
    body = response.json()
    assert body["error"] == "invalid_recording"
    assert REFERENCE_OUTSIDE.format(field="EEG.data") in body["message"]
    assert "/tmp" not in body["message"]


@pytest.mark.parametrize(
    ("variant", "problem"),
    [
        ("no fdt", "data file sub-02_task-oddball_eeg.fdt is missing"),
        ("short fdt", "holds 20476 bytes; the header declares"),
        ("two sets", "the zip must hold exactly one recording"),
    ],
)
def test_a_set_zip_without_its_whole_fdt_is_refused(client, tmp_path, variant, problem):
    path = _set_with_fdt(tmp_path)
    fdt = path.with_suffix(".fdt")
    if variant == "short fdt":
        fdt.write_bytes(fdt.read_bytes()[:20476])
    members = {"no fdt": [path], "short fdt": [path, fdt], "two sets": [path, fdt, path]}
    names = [path.name, fdt.name, "other.set"] if variant == "two sets" else None
    archive = _zip(path, *members[variant], names=names)
    response = post_recording(client, archive, rig_create_token(name="b")[1], **MAPPING)
    assert response.status_code == 400, response.json()
    assert problem in response.json()["message"]


@pytest.mark.parametrize("records", [30, 19, 0])
def test_a_gdf_whose_header_lies_is_refused_by_the_reader(client, tmp_path, records):
    data, names = signals(4, SFREQ, seconds=20)
    evts = events(data.shape[1], SFREQ, codes=(96, 1), n=10)
    path = write_gdf(tmp_path / "s.gdf", data, SFREQ, names, evts, n_records_field=records)
    response = post_recording(client, path, rig_create_token(name="b")[1], **MAPPING)
    assert response.status_code == 400
    body = response.json()
    assert body["error"] == "invalid_recording" and "data records" in body["message"]


def _bids_zip(tmp_path, events_tsv: str | None = None) -> Path:
    """A BIDS recording zipped with its events and channels tables (as errp upload sends
    it): an EDF whose own annotations are numbers, the table naming them target/standard."""
    import mne

    data, names, evts = oddball(SFREQ, n_events=40, seed=8, codes=(96, 1))
    raw = mne.io.RawArray(data, mne.create_info(names, float(SFREQ), "eeg"), verbose="error")
    raw.set_annotations(mne.Annotations([s / SFREQ for s, _ in evts], [0.0] * 40, ["7"] * 40))
    edf = tmp_path / "sub-03_task-oddball_eeg.edf"
    mne.export.export_raw(edf, raw, fmt="edf", verbose="error")
    label = {96: "target", 1: "standard"}
    events = tmp_path / "sub-03_task-oddball_events.tsv"
    events.write_text(events_tsv or "onset\tduration\tsample\ttrial_type\n" + "".join(
        f"{s / SFREQ}\t0\t{s}\t{label[c]}\n" for s, c in evts))  # fmt: skip
    channels = tmp_path / "sub-03_task-oddball_channels.tsv"
    channels.write_text("name\ttype\tstatus\n" + "".join(f"{n}\tEEG\tgood\n" for n in names))
    return _zip(edf, edf, events, channels)


def test_a_bids_recording_with_its_tables_is_stored_with_their_events(client, tmp_path):
    from recordings.models import Recording

    mapping = {**MAPPING, "error_events": "target", "correct_events": "standard"}
    response = post_recording(client, _bids_zip(tmp_path), rig_create_token(name="b")[1],
                              **mapping)  # fmt: skip
    assert response.status_code == 201, response.json()
    recording = Recording.objects.get()
    assert recording.file_format == "edf" and recording.n_markers == 40


@pytest.mark.parametrize(
    ("events", "problem"),
    [
        ("onset\ttrial_type\n999\ttarget\n", "lies outside the data"),
        ("onset\ttrial_type\nsoon\ttarget\n", "is not a number"),
        ("duration\ttrial_type\n1\ttarget\n", "no 'onset' column"),
    ],
)
def test_a_bids_recording_with_a_lying_events_table_is_refused(client, tmp_path, events,
                                                               problem):  # fmt: skip
    response = post_recording(client, _bids_zip(tmp_path, events), rig_create_token(name="b")[1],
                              **MAPPING)  # fmt: skip
    assert response.status_code == 400
    body = response.json()
    assert body["error"] == "invalid_recording" and problem in body["message"]
    assert "sub-03_task-oddball_events.tsv" in body["message"] and "/tmp" not in body["message"]
