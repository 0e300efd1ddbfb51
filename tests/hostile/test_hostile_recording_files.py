"""A rig token in hostile hands, uploading recording files built to read the server's files,
to learn what exists there, to leak text through error messages, or to exhaust memory and
disk, against a real platform (Daphne, the test database, the confined reader child).

Each cause is attacked in at least three ways (another syntax, another format, another
header); every test checks the status, the answer's text (no server path, size or file
contents, and the same answer whether the named file exists or not), what is stored
afterwards and, for the memory attacks, the peak memory of the web process and of the
reader child that did the read.
"""

from __future__ import annotations

import gzip
import os
from pathlib import Path

import pytest

from tests.hostile.recording_files import (
    brainvision_members,
    brainvision_reference_variants,
    fif_with_next_part,
    http_upload,
    replace_line,
    simulated_raw,
    understate_sizes,
    zip_of,
)

pytestmark = pytest.mark.integration

EXISTING = "/etc/passwd"
MISSING = "/etc/passwd-no-such-file-7f3a"
LEAKS = ("root:", "/etc/", "passwd", "no-such-file", "/var/", "/tmp/", "/work/", "Traceback",
         "Errno", "Permission", "No such file", "exists", "secret")  # fmt: skip


@pytest.fixture(scope="module")
def raw():
    return simulated_raw()


@pytest.fixture
def rigs(transactional_db):
    """Two rigs' real tokens: ``{"a": token, "b": token}``."""
    from recordings.services import rig_create_token

    return {"a": rig_create_token(name="rig-a")[1], "b": rig_create_token(name="rig-b")[1]}


@pytest.fixture
def web(daphne_server):
    from tests.hostile.recording_memory import web_process

    return web_process(daphne_server)


def _assert_clean(status: int, body: dict, *, expected_status=400, code=None, extra=()):
    """A refusal in ErrP Lab's words that names nothing of the server."""
    assert status == expected_status, body
    if code is not None:
        assert body.get("error") == code, body
    text = str(body)
    for leak in (*LEAKS, *extra):
        assert leak not in text, (leak, text)
    return body


def _stored_count(**filters) -> int:
    from recordings.models import Recording

    return Recording.objects.filter(**filters).count()


def _bv_zip(tmp_path: Path, raw, edit, name: str = "session.zip") -> bytes:
    members = brainvision_members(raw, tmp_path / "bv")
    members["session.vhdr"] = edit(members["session.vhdr"])
    return zip_of(tmp_path / name, members).read_bytes()


# ----------------------------------------------------- BrainVision: references to server files
@pytest.mark.parametrize(
    "variant", list(brainvision_reference_variants(EXISTING)), ids=lambda v: v.replace(" ", "-")
)
def test_a_brainvision_header_naming_a_server_file_gets_one_answer_whether_it_exists_or_not(
    daphne_server, rigs, raw, tmp_path, variant
):
    answers = []
    targets = [EXISTING, MISSING]
    if variant == "colon":  # climbing out, a device that never ends, a path under the root
        targets += ["../../../../etc/hostname", "/dev/zero", "var/secret_key"]
    for target in targets:
        edit = brainvision_reference_variants(target)[variant]
        status, body = http_upload(daphne_server, rigs["a"], "session.zip",
                                   _bv_zip(tmp_path, raw, edit))  # fmt: skip
        answers.append(_assert_clean(status, body, code="invalid_recording", extra=("hostname",)))
    assert all(answer == answers[0] for answer in answers), answers
    assert "names a file that is not part of this recording" in answers[0]["message"]
    assert _stored_count() == 0


@pytest.mark.parametrize(
    "header_lines",
    [
        ("DataFile=session.eeg", f"DataFile={EXISTING}"),  # a key twice
        ("DataFile=session.eeg", "", "[Common Infos]", f"DataFile={EXISTING}"),  # a section twice
        (f"DataFile={EXISTING}", "[Comment]", "[Comment]"),  # MNE's split on [Comment] fails
    ],
    ids=["duplicate-key", "duplicate-section", "two-comment-sections"],
)
def test_a_header_that_only_a_lenient_parser_would_read_is_refused_the_same_way(
    daphne_server, rigs, raw, tmp_path, header_lines
):
    answers = []
    for target in (EXISTING, MISSING):
        lines = [line.replace(EXISTING, target) for line in header_lines]
        edit = lambda header, lines=lines: replace_line(header, "DataFile", *lines)  # noqa: E731
        status, body = http_upload(daphne_server, rigs["a"], "session.zip",
                                   _bv_zip(tmp_path, raw, edit))  # fmt: skip
        answers.append(_assert_clean(status, body, code="invalid_recording"))
    assert answers[0] == answers[1]
    assert _stored_count() == 0


def _stored_paths(recording) -> tuple[Path, Path]:
    from django.conf import settings

    root = Path(settings.MEDIA_ROOT)
    return root / recording.original.name, root / recording.normalised.name


def test_no_format_reads_another_rigs_stored_recording(daphne_server, rigs, raw, tmp_path):
    """Rig B stores a FIF session; rig A names B's stored files from a BrainVision header
    (data file, marker file) and as a FIF next part (absolute path and ``../`` from the
    reader's folder): each refused, A stores nothing, B's recording is untouched."""
    from recordings.models import Recording

    genuine = tmp_path / "b_raw.fif"
    raw.save(genuine, verbose="error")
    status, body = http_upload(daphne_server, rigs["b"], "b_raw.fif", genuine.read_bytes())
    assert status == 201, body
    b = Recording.objects.get(pk=body["id"])
    original, normalised = _stored_paths(b)
    before = original.read_bytes()
    relative = os.path.relpath(original, Path(original).parents[2] / ".staging" / "x" / "reader")
    attacks = {
        "DataFile": _bv_zip(tmp_path, raw, lambda h: replace_line(h, "DataFile", f"DataFile: {normalised}")),
        "MarkerFile": _bv_zip(tmp_path, raw, lambda h: replace_line(h, "MarkerFile", f"MarkerFile={original}")),
        "FIF absolute": fif_with_next_part(tmp_path / "a.fif", str(original)).read_bytes(),
        "FIF relative": fif_with_next_part(tmp_path / "r.fif", relative).read_bytes(),
    }  # fmt: skip
    for what, data in attacks.items():
        name = "session.zip" if what.startswith(("Data", "Marker")) else "a_raw.fif"
        status, answer = http_upload(daphne_server, rigs["a"], name, data)
        _assert_clean(status, answer, code="invalid_recording", extra=(b.sha256, "recordings/"))
        assert "not part of this recording" in answer["message"], (what, answer)
    assert _stored_count(rig__name="rig-a") == 0
    assert original.read_bytes() == before and _stored_count() == 1


# ------------------------------------------------------------------- FIF: the "next part"
@pytest.mark.parametrize(
    ("existing", "missing"),
    [
        (EXISTING, MISSING),
        ("../../../../../../etc/hostname", "../../../../../../etc/no-such-file-2"),
        ("/dev/zero", "/dev/no-such-device"),
        ("itself", "itself"),  # MNE would read it again, and again
    ],
    ids=["absolute", "dot-dot", "device", "itself"],
)
@pytest.mark.parametrize("packed", [False, True], ids=["fif", "fif.gz"])
def test_a_fif_whose_next_part_leaves_the_upload_gets_one_answer(
    daphne_server, rigs, tmp_path, existing, missing, packed
):
    answers = []
    suffix = ".fif.gz" if packed else ".fif"
    for target in (existing, missing):
        target = f"original{suffix}" if target == "itself" else target
        data = fif_with_next_part(tmp_path / f"x{suffix}", target, gzip=packed).read_bytes()
        status, body = http_upload(daphne_server, rigs["a"], f"s_raw{suffix}", data)
        answers.append(_assert_clean(status, body, code="invalid_recording", extra=("hostname",)))
    assert answers[0] == answers[1]
    assert "the next part of a split FIF file names a file" in answers[0]["message"]
    assert _stored_count() == 0


def test_a_fif_naming_its_next_part_by_number_only_reads_nothing_outside(
    daphne_server, rigs, tmp_path
):
    """MNE builds ``<name>-1.fif`` from the part number: inside the reader's folder, where
    no such file is; the refusal says the recording is incomplete, in our words."""
    data = fif_with_next_part(tmp_path / "n.fif", None).read_bytes()
    status, body = http_upload(daphne_server, rigs["a"], "s_raw.fif", data)
    _assert_clean(status, body)
    assert body["error"] in ("invalid_recording", "not_eeg")
    assert _stored_count() == 0


# -------------------------------------------- reader exception text never reaches the client
def test_reader_errors_are_told_in_our_words_never_the_readers(daphne_server, rigs, raw, tmp_path):
    secret = "SECRET-LINE-4242"
    members = brainvision_members(raw, tmp_path / "ascii")
    members["session.vhdr"] = brainvision_reference_variants("session.eeg")["ascii with SkipLines"](
        members["session.vhdr"]
    )
    members["session.eeg"] = "\n".join(f"{secret} {i} x y" for i in range(50)).encode()
    attacks = {
        "session.zip": zip_of(tmp_path / "ascii.zip", members).read_bytes(),  # ASCII, SkipLines
        "s_raw.fif": b"\x00\x00\x00\x64" + secret.encode() * 40,  # not a FIF tag structure
        "s.edf": b"0       " + secret.encode().ljust(248, b" ") + b"\xff" * 600,
        "s.csv": (secret + "\t1\t2\n").encode() * 20,  # BrainFlow CSV with words
        "s.xdf": b"XDF:" + secret.encode() * 20,
    }
    for name, data in attacks.items():
        status, body = http_upload(daphne_server, rigs["a"], name, data)
        _assert_clean(status, body, extra=(secret, "ValueError", "could not convert"))
        assert body["error"] in ("invalid_recording", "not_eeg"), (name, body)
        assert body["message"].startswith(name), (name, body)  # names the upload's part
    assert _stored_count() == 0


@pytest.mark.parametrize("name", ["session.fdt", "session.vhdr", "session.vmrk"])
def test_formats_whose_files_name_other_files_are_not_read_alone(daphne_server, rigs, name):
    """A BrainVision header alone names files it lacks, and an EEGLAB .fdt or a .vmrk is only
    a part: none is read as a single upload (such a recording comes as a zip of its files)."""
    status, body = http_upload(daphne_server, rigs["a"], name, b"DataFile=/etc/passwd\n" * 4)
    _assert_clean(status, body, code="unsupported_format")
    assert _stored_count() == 0


@pytest.mark.parametrize(
    "data", [b"DataFile=/etc/passwd\n" * 4, b"MATLAB 5.0 MAT-file" + b"\0" * 200, b"\0" * 600]
)
def test_a_set_alone_is_read_as_a_single_file_eeglab_recording(daphne_server, rigs, data):
    """A single-file .set (its samples inside) is a recording; bytes that are not one are
    refused in ErrP Lab's words (a .set that names its .fdt: tests/eeg, tests/platform)."""
    status, body = http_upload(daphne_server, rigs["a"], "session.set", data)
    _assert_clean(status, body, extra=("MatReadError", "scipy"))
    assert body["error"] in ("invalid_recording", "not_eeg"), body
    assert _stored_count() == 0


# --------------------------------------------------------------------------- memory bombs
def _zeros_zip(tmp_path: Path, members: dict[str, int]) -> bytes:
    return zip_of(
        tmp_path / "bomb.zip", {n: b"\0" * size for n, size in members.items()}
    ).read_bytes()


@pytest.mark.parametrize(
    ("attack", "codes"),
    [
        ("one member of zeros", ("bad_archive", "too_large")),
        ("members whose headers understate their size", ("bad_archive", "not_eeg")),
        ("nine members", ("bad_archive",)),
        ("header of 14 million short lines", ("bad_archive", "too_large")),
        ("header over the line limit, under the ratio", ("invalid_recording",)),
        ("marker file over the line limit", ("invalid_recording",)),
        ("a 4 MB single-line CSV", ("invalid_recording",)),
    ],
)
def test_bombs_are_refused_within_bounded_memory(
    daphne_server, rigs, raw, tmp_path, web, attack, codes
):
    from tests.hostile.recording_memory import peak_memory

    rng = __import__("numpy").random.default_rng(7)
    name = "session.zip"
    if attack == "one member of zeros":
        data = _zeros_zip(tmp_path, {"session.vhdr": 100, "session.eeg": 64 * 1024**2})
    elif attack.startswith("members whose headers"):
        members = brainvision_members(raw, tmp_path / "bv")
        members["session.eeg"] = b"\0" * (64 * 1024**2)
        data = understate_sizes(zip_of(tmp_path / "lying.zip", members).read_bytes(), 1000)
    elif attack == "nine members":
        members = brainvision_members(raw, tmp_path / "bv")
        members.update({f"extra{i}.txt": b"x" for i in range(6)})
        data = zip_of(tmp_path / "nine.zip", members).read_bytes()
    elif attack.startswith("header of 14"):
        members = brainvision_members(raw, tmp_path / "bv")
        members["session.vhdr"] += b"a\n" * 14_000_000
        data = zip_of(tmp_path / "lines.zip", members).read_bytes()
    elif attack.startswith("header over"):
        members = brainvision_members(raw, tmp_path / "bv")
        noise = rng.integers(97, 123, (30_000, 3), dtype="u1")
        members["session.vhdr"] += b"".join(bytes(row) + b"\n" for row in noise)
        data = zip_of(tmp_path / "lines.zip", members).read_bytes()
    elif attack.startswith("marker file"):
        members = brainvision_members(raw, tmp_path / "bv")
        noise = rng.integers(97, 123, (600_000, 3), dtype="u1")
        members["session.vmrk"] += b"".join(bytes(row) + b"\n" for row in noise)
        data = zip_of(tmp_path / "lines.zip", members).read_bytes()
    else:
        name = "session.csv"
        data = bytes(rng.integers(48, 58, 4 * 1024**2, dtype="u1"))
    with peak_memory(web) as peaks:
        status, body = http_upload(daphne_server, rigs["a"], name, data)
    assert status in (400, 413), body
    _assert_clean(status, body, expected_status=status)
    assert body["error"] in codes, (attack, body)
    assert _stored_count() == 0
    assert peaks.web_mib < 3 * len(data) / 1024**2 + 64, (attack, peaks)
    assert peaks.reader_mib < 200, (attack, peaks)


def test_the_readers_memory_limit_comes_from_the_data_file_not_the_header(tmp_path):
    from recordings.sandbox import data_bytes, memory_budget

    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "session.vhdr").write_bytes(b"x" * 1000)
    small = memory_budget(data_bytes(folder))
    (folder / "session.eeg").write_bytes(b"\0" * 8 * 1024**2)
    large = memory_budget(data_bytes(folder))
    assert large - small >= 12 * 8 * 1024**2
    assert memory_budget(10**13) == memory_budget(10**12)  # a ceiling
    assert memory_budget(1, compressed=True) == memory_budget(10**13)


# ------------------------------------------------------------ what is stored, and quotas
def test_a_genuine_upload_is_stored_once_with_its_figures_and_no_bloat(
    daphne_server, rigs, raw, tmp_path, web
):
    from recordings.models import Recording
    from tests.hostile.recording_memory import peak_memory

    data = zip_of(tmp_path / "session.zip", brainvision_members(raw, tmp_path / "bv")).read_bytes()
    with peak_memory(web) as peaks:
        status, body = http_upload(daphne_server, rigs["a"], "session.zip", data)
    assert status == 201, body
    recording = Recording.objects.get(pk=body["id"])
    original, normalised = _stored_paths(recording)
    assert recording.stored_bytes == original.stat().st_size + normalised.stat().st_size
    assert recording.stored_bytes <= 4 * len(data)  # float32 copy of float32 data + the zip
    assert {"erp", "spectrum", "topography"} <= set(recording.report["views"])
    assert peaks.web_mib < 64, peaks  # the web process never loaded the recording


def _client_upload(client, token: str, path: Path, name: str):
    from django.core.files.uploadedfile import SimpleUploadedFile

    return client.post(
        "/api/recordings/",
        {"subject": "S01", "game": "auto", "file": SimpleUploadedFile(name, path.read_bytes())},
        HTTP_AUTHORIZATION=f"Token {token}",
    )


@pytest.mark.parametrize(
    ("setting", "value"),
    [
        ("ERRP_RIG_STORAGE_QUOTA_MB", "0.5"),  # this rig's quota
        ("ERRP_STORAGE_QUOTA_MB", "0.5"),  # everyone's quota
        ("ERRP_STORAGE_MIN_FREE_MB", str(10**9)),  # the disk
    ],
)
def test_an_upload_past_a_storage_quota_is_a_507_before_anything_is_stored(
    client, rigs, raw, tmp_path, monkeypatch, settings, setting, value
):
    settings.MEDIA_ROOT = tmp_path / "media"
    first = tmp_path / "first_raw.fif"
    raw.save(first, verbose="error")
    assert _client_upload(client, rigs["b"], first, first.name).status_code == 201
    second = tmp_path / "second_raw.fif"
    simulated_raw(seed=4).save(second, verbose="error")
    monkeypatch.setenv(setting, value)
    response = _client_upload(client, rigs["a"], second, second.name)
    body = _assert_clean(response.status_code, response.json(), expected_status=507,
                         code="quota_exceeded")  # fmt: skip
    assert "ERRP_" in body["message"] or "disk" in body["message"]
    assert _stored_count() == 1
    staged = list((tmp_path / "media" / "recordings" / ".staging").glob("*"))
    assert staged == []  # nothing half-written left behind


def test_one_rigs_quota_does_not_stop_another_rig(
    client, rigs, raw, tmp_path, monkeypatch, settings
):
    settings.MEDIA_ROOT = tmp_path / "media"
    first = tmp_path / "first_raw.fif"
    raw.save(first, verbose="error")
    assert _client_upload(client, rigs["b"], first, first.name).status_code == 201
    from recordings.models import Recording

    used_mb = Recording.objects.get().stored_bytes / 1024**2
    monkeypatch.setenv("ERRP_RIG_STORAGE_QUOTA_MB", f"{used_mb * 1.5:.3f}")
    second = tmp_path / "second_raw.fif"
    simulated_raw(seed=4).save(second, verbose="error")
    assert _client_upload(client, rigs["b"], second, second.name).status_code == 507
    assert _client_upload(client, rigs["a"], second, second.name).status_code == 201


def test_a_compressed_fif_is_budgeted_at_the_ceiling_not_its_size(
    daphne_server, rigs, raw, tmp_path
):
    """A .fif.gz's data size is known only once expanded: read within the ceiling and
    stored like its plain twin."""
    plain = tmp_path / "g_raw.fif"
    raw.save(plain, verbose="error")
    packed = gzip.compress(plain.read_bytes())
    status, body = http_upload(daphne_server, rigs["a"], "g_raw.fif.gz", packed)
    assert status == 201, body
    assert body["n_markers"] == 24


def _get(base_url: str, path: str, cookie: str) -> tuple[int, bytes]:
    import http.client
    from urllib.parse import urlsplit

    where = urlsplit(base_url)
    connection = http.client.HTTPConnection(where.hostname, where.port, timeout=120)
    try:
        connection.request("GET", path, headers={"Cookie": cookie})
        response = connection.getresponse()
        return response.status, response.read()
    finally:
        connection.close()


def test_concurrent_uploads_and_the_session_page_never_load_a_recording_in_the_web_process(
    daphne_server, rigs, tmp_path, web
):
    """Two rigs upload 20-minute sessions at once, then staff open one's session page and
    page through it: the web process's memory stays flat (the readers hold the samples, the
    page reads its 10 s), far below one recording's samples."""
    from concurrent.futures import ThreadPoolExecutor

    from errp.testing import staff_session_cookie
    from tests.hostile.recording_memory import peak_memory

    files = {}
    for rig, seed in (("a", 11), ("b", 12)):
        path = tmp_path / f"{rig}_raw.fif"
        simulated_raw(actions=790, seed=seed).save(path, verbose="error")
        files[rig] = path.read_bytes()
    samples_mib = len(files["a"]) * 2 / 1024**2  # float64 in memory of float32 on disk
    with peak_memory(web) as upload_peaks, ThreadPoolExecutor(2) as pool:
        answers = list(pool.map(
            lambda rig: http_upload(daphne_server, rigs[rig], f"{rig}_raw.fif", files[rig]),
            ("a", "b"),
        ))  # fmt: skip
    assert [status for status, _ in answers] == [201, 201], answers
    cookie = staff_session_cookie()
    recording, other = answers[0][1]["id"], answers[1][1]["id"]
    # the first page a web process shows imports MNE and the charts (once per process)
    assert _get(daphne_server, f"/recordings/{other}/?channel=Cz", cookie)[0] == 200
    with peak_memory(web) as page_peaks:
        for query in ("", "?t=600", "?channel=Pz"):  # the page, another page, a channel
            status, page = _get(daphne_server, f"/recordings/{recording}/{query}", cookie)
            assert status == 200 and b"Raw signal" in page, query
    assert samples_mib > 15
    assert upload_peaks.web_mib < 2 * len(files["a"]) / 1024**2 + 32, upload_peaks
    assert page_peaks.web_mib < samples_mib / 2, (page_peaks, samples_mib)  # measured: +6 MiB
