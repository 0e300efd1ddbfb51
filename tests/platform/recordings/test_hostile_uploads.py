"""Hostile files a rig token (or a stolen one) could send: each is refused with a 4xx and a
message ErrP Lab wrote, nothing is stored, and no server path, file content or third-party
exception text reaches the client. Every file is built here."""

from __future__ import annotations

import gzip
import zipfile
from pathlib import Path

import pytest

from recordings.models import Recording
from recordings.services import rig_create_token
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db

XDF_EXAMPLES = Path(__file__).resolve().parents[2] / "data" / "xdf"


def _upload(client, path: Path):
    return post_recording(client, path, rig_create_token(name="bench")[1])


def _assert_refused_cleanly(response, settings, *, status=400, code=None):
    assert response.status_code == status, response.content
    body = response.json()
    if code is not None:
        assert body["error"] == code, body
    text = response.content.decode()
    for secret in (
        str(settings.MEDIA_ROOT),
        str(settings.FILE_UPLOAD_TEMP_DIR),
        "root:",
        "Traceback",
    ):
        assert secret not in text, (secret, text)
    assert Recording.objects.count() == 0
    return body


def _brainvision(tmp: Path, raw, header_edit) -> Path:
    from eeg.io import write_brainvision

    header = write_brainvision(tmp / "session.vhdr", raw)
    text = header.read_text(encoding="latin-1")
    header.write_text(header_edit(text), encoding="latin-1")
    archive = tmp / "session.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in tmp.glob("session.*"):
            if path.suffix in (".vhdr", ".vmrk", ".eeg"):
                zf.write(path, path.name)
    return archive


def _point_data_file_at(target: str):
    def edit(text: str) -> str:
        lines = [
            f"DataFile={target}" if line.startswith("DataFile=") else line
            for line in text.splitlines()
        ]
        return "\n".join(lines) + "\n"

    return edit


@pytest.mark.parametrize("target", ["/etc/passwd", "../../secret_key", "/dev/zero"])
def test_a_brainvision_header_may_only_name_files_of_its_archive(
    client, maze_raw, tmp_path, settings, target
):
    archive = _brainvision(tmp_path, maze_raw, _point_data_file_at(target))
    body = _assert_refused_cleanly(_upload(client, archive), settings, code="invalid_recording")
    assert "DataFile names a file that is not part of this recording" in body["message"]


@pytest.mark.parametrize("target", ["C:\\Windows\\win.ini", "missing.eeg"])
def test_a_brainvision_header_naming_a_file_the_zip_lacks_is_refused(
    client, maze_raw, tmp_path, settings, target
):
    archive = _brainvision(tmp_path, maze_raw, _point_data_file_at(target))
    body = _assert_refused_cleanly(_upload(client, archive), settings, code="invalid_recording")
    assert "is missing (the header names it)" in body["message"]


def test_a_marker_file_outside_the_archive_is_refused_too(client, maze_raw, tmp_path, settings):
    def edit(text: str) -> str:
        return "\n".join(
            "MarkerFile=/etc/hostname" if line.startswith("MarkerFile=") else line
            for line in text.splitlines()
        )

    archive = _brainvision(tmp_path, maze_raw, edit)
    body = _assert_refused_cleanly(_upload(client, archive), settings, code="invalid_recording")
    assert "MarkerFile names a file that is not part of this recording" in body["message"]


def test_a_zip_member_named_dot_dot_is_a_clear_refusal(client, tmp_path, settings):
    archive = tmp_path / "session.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("a/..", b"x" * 100)
        zf.writestr("session.vhdr", b"Brain Vision Data Exchange Header File Version 1.0\n")
    _assert_refused_cleanly(_upload(client, archive), settings, code="bad_archive")


def test_a_zip_expanding_past_the_upload_limit_is_refused_while_unpacking(
    client, tmp_path, settings
):
    settings.RECORDINGS_MAX_UPLOAD_BYTES = 1024 * 1024
    archive = tmp_path / "session.zip"
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("session.eeg", b"\0" * (4 * 1024 * 1024))  # 4 MiB of zeros, ~4 kB zipped
        zf.writestr("session.vhdr", b"x")
    response = _upload(client, archive)
    assert response.status_code in (400, 413)  # the ratio cap or the absolute one
    _assert_refused_cleanly(response, settings, status=response.status_code)


def test_an_openvibe_header_with_a_zero_rate_is_a_clear_refusal(client, tmp_path, settings):
    path = tmp_path / "session.csv"
    path.write_text(
        "Time:0Hz,Epoch,Cz,Pz,Event Id,Event Date,Event Duration\n0,0,1.0,2.0,,,\n1,0,1.0,2.0,,,\n"
    )
    body = _assert_refused_cleanly(_upload(client, path), settings, code="invalid_recording")
    assert "0 Hz is not a rate" in body["message"]


def test_garbage_with_a_recording_suffix_gets_our_message_not_the_readers(
    client, tmp_path, settings
):
    path = tmp_path / "session.edf"
    path.write_bytes(b"0       " + b"\xff" * 400)
    body = _assert_refused_cleanly(_upload(client, path), settings)
    assert body["error"] in ("not_eeg", "invalid_recording")
    if body["error"] == "not_eeg":
        assert body["message"] == "not a readable EDF recording: the file could not be parsed"


def test_an_xdfz_is_read_like_the_xdf_it_compresses(client, tmp_path, settings):
    plain = XDF_EXAMPLES / "minimal.xdf"
    packed = tmp_path / "minimal.xdfz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    as_xdf = _upload(client, plain).json()
    as_xdfz = _assert_refused_cleanly(_upload(client, packed), settings)
    assert as_xdfz["error"] == as_xdf["error"] and as_xdfz["error"] != "not_eeg"


def _xdf_chunk(tag: int, content: bytes) -> bytes:
    import struct

    body = struct.pack("<H", tag) + content
    return bytes([4]) + struct.pack("<I", len(body)) + body


def _xdf_declaring(samples: int) -> bytes:
    import struct

    header = b"<?xml version='1.0'?><info><version>1.0</version></info>"
    stream = (
        b"<?xml version='1.0'?><info><name>m</name><type>Markers</type>"
        b"<channel_count>1</channel_count><nominal_srate>0</nominal_srate>"
        b"<channel_format>string</channel_format></info>"
    )
    sid = struct.pack("<I", 1)
    declared = bytes([4]) + struct.pack("<I", samples)
    return (
        b"XDF:" + _xdf_chunk(1, header) + _xdf_chunk(2, sid + stream)
        + _xdf_chunk(3, sid + declared + b"\x00\x01a")
    )  # fmt: skip


def test_a_tiny_xdf_declaring_millions_of_samples_is_refused_before_allocating(
    client, tmp_path, settings
):
    import time

    path = tmp_path / "bomb.xdf"
    path.write_bytes(_xdf_declaring(60_000_000))
    assert path.stat().st_size < 400
    started = time.perf_counter()
    body = _assert_refused_cleanly(_upload(client, path), settings, code="invalid_recording")
    assert time.perf_counter() - started < 5  # not the 24 s (and 3.3 GB) of allocating it
    assert "declares 60000000 samples" in body["message"]


def test_an_xdfz_that_expands_past_the_limit_is_refused_while_scanning(tmp_path):
    from eeg.io.base import RecordingError
    from eeg.io.xdf import check_declared_sizes

    path = tmp_path / "bomb.xdfz"
    filler = _xdf_chunk(1, b"<info/>" + b" " * (4 * 1024 * 1024))
    path.write_bytes(gzip.compress(b"XDF:" + filler))
    with pytest.raises(RecordingError, match="expands past"):
        check_declared_sizes(path, max_decompressed=1024 * 1024)
