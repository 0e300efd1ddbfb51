"""``errp upload`` sends sessions to a running platform and never duplicates them."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from errp.processes import free_port
from rig.upload import UploadError, upload_file

ERRP = Path(sys.executable).parent / "errp"
pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


@pytest.fixture(scope="module")
def session_file(tmp_path_factory):
    from eeg.simulate import cohort, simulate_session

    raw = simulate_session(cohort(5)[1], "catch", 20, seed=11, pause=2.0)
    path = tmp_path_factory.mktemp("rig") / "S02_catch_raw.fif"
    raw.save(path, verbose="error")
    return path


@pytest.fixture(scope="module")
def small_raw():
    from eeg.simulate import cohort, simulate_session

    return simulate_session(cohort(5)[1], "catch", 6, seed=12, pause=1.0)


def _errp_upload(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ERRP), "upload", *args], capture_output=True, text=True, timeout=120)


def test_upload_stores_once_and_a_second_upload_is_recognised(daphne_server, session_file):
    from recordings.models import Recording
    from recordings.services import rig_create_token

    token = rig_create_token(name="bench-1")[1]
    common = ["--server", daphne_server, "--token", token, "--subject", "S02", "--game", "catch"]
    first = _errp_upload(str(session_file), *common, "--json")
    assert first.returncode == 0, first.stderr
    answer = json.loads(first.stdout)[0]
    assert answer["status"] == 201 and answer["n_markers"] == 20
    again = _errp_upload(str(session_file), *common)
    assert again.returncode == 0, again.stderr
    assert f"already on the server as recording {answer['id']}" in again.stdout
    from rig.outbox import sha256_file

    # one recording of these bytes (whatever another test's server may have left behind)
    assert Recording.objects.filter(sha256=sha256_file(session_file)).count() == 1


def test_a_refused_file_gives_the_servers_reason_and_a_non_zero_exit(daphne_server, session_file):
    from recordings.services import rig_create_token

    token = rig_create_token(name="bench-1")[1]
    result = _errp_upload(
        str(session_file),
        "--server",
        daphne_server,
        "--token",
        token,
        "--subject",
        "S02",
        "--game",
        "maze",
    )
    assert result.returncode == 1
    assert "game_mismatch" in result.stderr and "markers are from catch" in result.stderr


def test_a_bad_token_is_refused(daphne_server, session_file):
    result = _errp_upload(
        str(session_file),
        "--server",
        daphne_server,
        "--token",
        "wrong",
        "--subject",
        "S02",
        "--game",
        "catch",
    )
    assert result.returncode == 1 and "401" in result.stderr


def test_an_unreachable_server_is_retried_then_reported(session_file):
    port = free_port()  # nothing listens there
    with pytest.raises(UploadError, match=r"not uploaded after 3 tries \(ConnectionRefusedError"):
        upload_file(
            session_file,
            server=f"http://127.0.0.1:{port}",
            token="t",
            subject="S02",
            game="catch",
            retries=2,
            backoff=0.01,
        )


def test_every_format_errp_lab_writes_uploads_with_its_side_cars(daphne_server, tmp_path):
    """A BrainVision .vhdr goes with the .eeg and .vmrk it names (zipped), an OpenViBE .csv
    with its .markers.json; the subject comes from each file's name and the game from its
    markers; side-cars given on the command line are not sent on their own."""
    from eeg.io import write_recording
    from eeg.simulate import cohort, simulate_session
    from recordings.models import Recording
    from recordings.services import rig_create_token

    subjects = cohort(5)
    write_recording(
        tmp_path / "sub-11_maze.vhdr", simulate_session(subjects[0], "maze", 10, seed=4)
    )
    write_recording(
        tmp_path / "P03_wobble.csv", simulate_session(subjects[2], "wobble", 10, seed=5), "openvibe"
    )
    token = rig_create_token(name="bench-7")[1]
    files = sorted(str(p) for p in tmp_path.iterdir())
    assert len(files) == 5
    done = _errp_upload(*files, "--server", daphne_server, "--token", token, "--json")
    assert done.returncode == 0, done.stderr
    answers = json.loads(done.stdout)
    assert len(answers) == 2 and {a["status"] for a in answers} == {201}
    stored = {
        r.original_name: (r.subject.code, r.game, r.n_markers)
        for r in Recording.objects.filter(rig__name="bench-7")
    }
    assert stored == {
        "sub-11_maze.zip": ("11", "maze", 10),
        "P03_wobble.csv": ("P03", "wobble", 10),
    }


def test_markers_given_explicitly_and_subjects_that_cannot_be_found(daphne_server, tmp_path):
    from eeg.io import write_recording
    from eeg.simulate import cohort, simulate_session
    from recordings.services import rig_create_token

    write_recording(
        tmp_path / "run.csv", simulate_session(cohort(5)[3], "catch", 8, seed=6), "openvibe"
    )
    table = tmp_path / "codes.json"
    (tmp_path / "run.markers.json").rename(table)
    token = rig_create_token(name="bench-8")[1]
    common = ["--server", daphne_server, "--token", token]
    nameless = _errp_upload(str(tmp_path / "run.csv"), *common)
    assert nameless.returncode == 2 and "no subject for" in nameless.stderr
    no_table = _errp_upload(str(tmp_path / "run.csv"), *common, "--subject", "S04")
    assert no_table.returncode == 1 and "refused (4" in no_table.stderr  # no codes, no markers
    done = _errp_upload(
        str(tmp_path / "run.csv"), *common, "--subject", "S04", "--markers", str(table)
    )
    assert done.returncode == 0, done.stderr
    two = _errp_upload(str(tmp_path / "run.csv"), str(table), *common, "--markers", str(table))
    assert two.returncode == 2 and "--markers goes with one recording" in two.stderr


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (("DataFile=lone.eeg", "DataFile=lone.eeg"), "its DataFile lone.eeg is not beside it"),
        (("DataFile=lone.eeg", "datafile: other.eeg"), "its DataFile other.eeg is not beside it"),
        (("MarkerFile=lone.vmrk", "MarkerFile=gone.vmrk"), "its MarkerFile gone.vmrk is not"),
        (("DataFile=lone.eeg", "DataFile=../lone.eeg"), "DataFile names a file that is not part"),
        (("DataFile=lone.eeg", "DataFile=/etc/passwd"), "DataFile names a file that is not part"),
        (("[Common Infos]", "[Uncommon]"), "the header is not a valid BrainVision header"),
    ],
)
def test_a_brainvision_header_without_its_partners_is_refused_before_sending(
    tmp_path, small_raw, edit, problem
):
    """The partners are the files the header names, read as MNE's reader reads them; a name
    outside the folder is refused whether or not the file exists there."""
    from eeg.io import write_brainvision

    vhdr = write_brainvision(tmp_path / "lone.vhdr", small_raw)
    if "DataFile" in problem:
        (tmp_path / "lone.eeg").rename(tmp_path.parent / "lone.eeg")  # exists, outside
    vhdr.write_text(vhdr.read_text().replace(*edit))
    with pytest.raises(UploadError, match=problem):
        upload_file(vhdr, server="http://127.0.0.1:9", token="x", subject="S01")


def test_subjects_are_read_from_file_names_as_the_upload_page_reads_them():
    from rig.upload import subject_from_name

    assert subject_from_name("sub-07_task-maze_eeg.vhdr") == "07"
    assert subject_from_name("S03_wobble_raw.fif") == "S03"
    assert subject_from_name("p12-catch.csv") == "P12"
    assert subject_from_name("session_2024.fif") == ""


def test_every_format_errp_simulate_writes_is_accepted(daphne_server, tmp_path):
    from recordings.models import Recording
    from recordings.services import rig_create_token

    errp = ERRP.parent / "errp"
    files = []
    for i, fmt in enumerate(("fif", "edf", "brainvision", "openvibe", "brainflow")):
        out = tmp_path / fmt
        # a session of its own each (one session in two formats is a duplicate: the 409)
        done = subprocess.run(
            [str(errp), "simulate", "--subjects", "1", "--games", "catch", "--n-actions", "8",
             "--format", fmt, "--seed", str(10 + i), "--out", str(out), "--quiet"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        files += [str(p) for p in sorted(out.rglob("*")) if p.is_file() and "params" not in p.name]
    token = rig_create_token(name="bench-sim")[1]
    upload = _errp_upload(*files, "--server", daphne_server, "--token", token, "--json")
    assert upload.returncode == 0, upload.stderr
    answers = json.loads(upload.stdout)
    assert [a["status"] for a in answers] == [201] * 5, answers
    stored = Recording.objects.filter(rig__name="bench-sim")
    assert stored.count() == 5  # OpenViBE and BrainFlow are both "csv", told apart on reading
    assert {r.file_format for r in stored} == {"fif", "edf", "brainvision", "csv"}
    assert {(r.subject.code, r.game, r.n_markers) for r in stored} == {("S01", "catch", 8)}


def _names(paths) -> list[str]:
    return sorted(p.name for p in paths)


def test_the_files_that_travel_with_a_recording_come_from_the_one_table(tmp_path, small_raw):
    """BrainVision's partners, EEGLAB's .fdt when there is one, a BIDS recording's events and
    channels side-cars, a CSV's marker code table; nothing for a lone file."""
    import shutil

    from eeg.io import write_recording
    from rig.upload import marker_sidecar, partner_files, recording_zip

    vhdr = write_recording(tmp_path / "sub-01_task-x_eeg.vhdr", small_raw, "brainvision")
    (tmp_path / "sub-01_task-x_events.tsv").write_text("onset\tduration\n")
    (tmp_path / "sub-01_task-x_channels.tsv").write_text("name\ttype\tunits\n")
    assert _names(partner_files(vhdr)) == [
        "sub-01_task-x_channels.tsv", "sub-01_task-x_eeg.eeg", "sub-01_task-x_eeg.vmrk",
        "sub-01_task-x_events.tsv",
    ]  # fmt: skip
    edf = write_recording(tmp_path / "sub-01_task-y_eeg.edf", small_raw, "edf")
    assert partner_files(edf) == []
    shutil.copy(tmp_path / "sub-01_task-x_events.tsv", tmp_path / "sub-01_task-y_events.tsv")
    assert _names(partner_files(edf)) == ["sub-01_task-y_events.tsv"]
    csv = write_recording(tmp_path / "s.csv", small_raw, "openvibe")
    assert partner_files(csv) == [] and marker_sidecar(csv) == tmp_path / "s.markers.json"
    assert marker_sidecar(edf) is None
    (tmp_path / "s.markers.json").rename(tmp_path / "s.markers.tsv")
    assert marker_sidecar(csv) == tmp_path / "s.markers.tsv"
    import zipfile

    out = tmp_path / "out"
    out.mkdir()
    with zipfile.ZipFile(recording_zip(vhdr, out)) as zf:
        assert sorted(zf.namelist()) == sorted([vhdr.name, *(p.name for p in partner_files(vhdr))])


@pytest.mark.parametrize("fdt", [True, False])
def test_an_eeglab_set_travels_with_its_fdt_when_it_has_one(tmp_path, fdt):
    from rig.upload import partner_files
    from tests.eeg.external_files import events, signals, write_eeglab

    data, names = signals(4, 256.0, seconds=4)
    path = write_eeglab(tmp_path / "a.set", data, 256.0, names,
                        events(data.shape[1], 256.0, codes=("S 1",), n=2), fdt=fdt)  # fmt: skip
    assert _names(partner_files(path)) == (["a.fdt"] if fdt else [])
    if fdt:
        (tmp_path / "a.fdt").unlink()
        with pytest.raises(UploadError, match="its EEG.data a.fdt is not beside it"):
            partner_files(path)


def test_errp_upload_of_a_bids_dataset_folder(daphne_server, tmp_path):
    """Each recording of the dataset is sent zipped with its events and channels tables and
    stored with the mapping; a folder without recordings is refused naming it."""
    from recordings.models import Recording
    from recordings.services import rig_create_token
    from rig.cli import recordings_of
    from tests.eeg.test_eeg_io_bids_dataset import _dataset

    (tmp_path / "ds").mkdir()
    root = _dataset(tmp_path / "ds")
    assert [Path(p).name for p in recordings_of([str(root)])] == [
        "sub-01_task-oddball_eeg.edf", "sub-02_ses-1_task-oddball_eeg.bdf",
    ]  # fmt: skip
    token = rig_create_token(name="bench-bids")[1]
    common = ["--server", daphne_server, "--token", token, "--error-events", "target",
              "--correct-events", "standard", "--json"]  # fmt: skip
    upload = _errp_upload(str(root), *common)
    assert upload.returncode == 0, upload.stderr
    assert [a["status"] for a in json.loads(upload.stdout)] == [201, 201]
    stored = Recording.objects.filter(rig__name="bench-bids")
    assert {(r.subject.code, r.task, r.n_markers) for r in stored} == {
        ("01", "oddball", 80), ("02", "oddball", 80),
    }  # fmt: skip
    empty = tmp_path / "empty"
    empty.mkdir()
    refused = _errp_upload(str(empty), *common, "--subject", "S09")
    assert refused.returncode != 0 and "no EEG recording in the folder" in refused.stderr
