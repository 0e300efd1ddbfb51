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
