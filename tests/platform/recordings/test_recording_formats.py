"""Every session format a lab rig writes is accepted through the API, with its markers."""

import zipfile
from pathlib import Path

import pytest

from recordings.models import Recording
from recordings.services import rig_create_token
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db

XDF_EXAMPLES = Path(__file__).resolve().parents[2] / "data" / "xdf"


def _edf(tmp, raw):
    from eeg.io import write_edf

    return write_edf(tmp / "session.edf", raw), None


def _brainvision_zip(tmp, raw):
    from eeg.io import write_brainvision

    header = write_brainvision(tmp / "session.vhdr", raw)
    archive = tmp / "session.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in header.parent.glob("session.*"):
            if path.suffix in (".vhdr", ".vmrk", ".eeg"):
                zf.write(path, f"nested/dir/{path.name}")
    return archive, None


def _brainflow(tmp, raw):
    from eeg.io import write_brainflow_csv

    csv, table = write_brainflow_csv(tmp / "session.csv", raw)
    return csv, table


def _openvibe(tmp, raw):
    from eeg.io import write_openvibe_csv

    out = write_openvibe_csv(tmp / "session.csv", raw)
    return out if isinstance(out, tuple) else (out, None)


@pytest.mark.parametrize(
    "writer",
    [_edf, _brainvision_zip, _brainflow, _openvibe],
    ids=["edf", "brainvision-zip", "brainflow-csv", "openvibe-csv"],
)
def test_a_session_in_each_format_is_stored_with_every_marker(client, tmp_path, maze_raw, writer):
    main, table = writer(tmp_path, maze_raw)
    response = post_recording(
        client,
        Path(main),
        rig_create_token(name="bench")[1],
        markers=Path(table) if table else None,
    )
    assert response.status_code == 201, response.json()
    body = response.json()
    assert body["n_markers"] == len(maze_raw.annotations)
    assert body["n_channels"] >= 16 and abs(body["sfreq"] - maze_raw.info["sfreq"]) < 1e-6
    recording = Recording.objects.get(pk=body["id"])
    assert recording.report["erp"] is not None


def test_a_numeric_marker_csv_without_its_table_is_refused(client, tmp_path, maze_raw):
    main, _table = _brainflow(tmp_path, maze_raw)
    response = post_recording(client, Path(main), rig_create_token(name="bench")[1])
    assert response.status_code == 400
    assert Recording.objects.count() == 0


def test_a_labrecorder_xdf_without_sap_markers_is_read_and_refused_for_that(client):
    example = XDF_EXAMPLES / "minimal.xdf"
    if not example.exists():
        pytest.skip("the XDF test files are not in tests/data/xdf yet")
    response = post_recording(client, example, rig_create_token(name="bench")[1])
    assert response.status_code == 400
    assert response.json()["error"] in {"no_markers", "invalid_recording", "unknown_channels"}
