"""Credentials before bodies: the web server as ``errp serve`` starts it (``errp.web_server``
+ ``core.body_limits``) reads a body larger than the anonymous limit only after its
credential checked out against the database; hostile clients on raw sockets."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import pytest

from errp.processes import free_port, web_process
from tests.hostile.http_raw import filler, head, multipart_body, multipart_length, rss_mb, send

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

KIB, MIB = 1024, 1024**2
MULTIPART = {"Content-Type": "multipart/form-data; boundary=errpbound"}


def _server(env, folder):
    port = free_port()
    return port, web_process(port, folder, env).start(timeout=60)


@pytest.fixture(scope="module")
def small_limit_server(process_env, tmp_path_factory):
    """Upload limit 2 MiB (3 MiB with the multipart allowance)."""
    port, process = _server(
        {**process_env, "ERRP_MAX_UPLOAD_MB": "2"}, tmp_path_factory.mktemp("web")
    )
    yield port, process
    process.stop()


@pytest.fixture
def rig_token():
    from recordings.services import rig_create_token

    return rig_create_token(name="limits-rig")[1]


@pytest.fixture
def jobs_token():
    from django.contrib.auth import get_user_model

    from jobs.services import api_token_create

    user = get_user_model().objects.create_user("limits-api", is_staff=True)
    return api_token_create(user=user, name="limits")[1]


def _session_cookie(user) -> str:
    from django.contrib.sessions.backends.db import SessionStore

    session = SessionStore()
    session["_auth_user_id"] = str(user.pk)
    session["_auth_user_backend"] = "django.contrib.auth.backends.ModelBackend"
    session["_auth_user_hash"] = user.get_session_auth_hash()
    session.create()
    return f"sessionid={session.session_key}"


def _user(name: str, **flags):
    from django.contrib.auth import get_user_model

    return get_user_model().objects.create_user(name, password="pw-" + name, **flags)


def _temp_files() -> set[Path]:
    return {p for p in Path(tempfile.gettempdir()).iterdir() if p.is_file()}


def test_an_anonymous_large_body_is_refused_before_it_is_read(small_limit_server):
    port, process = small_limit_server
    rss_before, files_before = rss_mb(process.pid), _temp_files()
    answer = send(
        port,
        head("POST", "/api/recordings/", MULTIPART, length=2 * MIB),
        multipart_body(2 * MIB),
    )
    assert answer.status == 401 and answer.json()["error"] == "unauthorised"
    assert "none was sent" in answer.json()["message"]
    assert answer.headers["connection"] == "close"
    time.sleep(0.3)
    assert rss_mb(process.pid) - rss_before < 20  # nothing of the body was kept
    assert _temp_files() <= files_before  # and nothing written to the temp folder


@pytest.mark.parametrize(
    "credential",
    [
        {"Authorization": "Token junk"},
        {"Authorization": "Bearer junk"},
        {"Authorization": "Token errpj_madeup-jobs-token"},
        {"Authorization": "Basic YWRtaW46YWRtaW4="},
        {"Authorization": "Token " + "A" * 5000},
        {"Cookie": "sessionid=forged0123456789abcdefghijklmnopq"},
        {"Cookie": "csrftoken=x; sessionid="},
    ],
    ids=["token", "bearer", "jobs-prefix", "basic", "huge-token", "forged-session", "empty"],
)
@pytest.mark.parametrize(
    "content_type",
    ["multipart/form-data; boundary=errpbound", "application/x-www-form-urlencoded",
     "application/octet-stream"],
    ids=["multipart", "urlencoded", "raw"],
)  # fmt: skip
def test_a_made_up_credential_does_not_lift_the_limit(small_limit_server, credential, content_type):
    port, _ = small_limit_server
    answer = send(
        port,
        head("POST", "/api/recordings/", {**credential, "Content-Type": content_type},
             length=2 * MIB),
        filler(2 * MIB),
    )  # fmt: skip
    assert answer.status == 401, answer
    message = answer.json()["message"]
    assert message.startswith("a request body over 64 KiB needs a valid credential")


def test_a_valid_session_that_is_not_staff_or_no_longer_valid_is_refused(small_limit_server):
    from django.contrib.sessions.models import Session
    from django.utils import timezone

    port, _ = small_limit_server
    participant = _session_cookie(_user("limits-participant"))
    inactive_staff = _session_cookie(_user("limits-gone", is_staff=True, is_active=False))
    expired = _session_cookie(_user("limits-expired", is_staff=True))
    Session.objects.filter(session_key=expired.split("=")[1]).update(
        expire_date=timezone.now() - timezone.timedelta(seconds=1)
    )
    changed = _user("limits-changed", is_staff=True)
    old_password = _session_cookie(changed)
    changed.set_password("a new one")
    changed.save()
    for cookie in (participant, inactive_staff, expired, old_password):
        answer = send(
            port, head("POST", "/recordings/upload/", {**MULTIPART, "Cookie": cookie},
                       length=MIB), filler(MIB),
        )  # fmt: skip
        assert answer.status == 401 and "not valid" in answer.json()["message"], cookie


def test_valid_credentials_reach_the_view_with_their_own_limit(
    small_limit_server, rig_token, jobs_token
):
    port, _ = small_limit_server
    staff = _session_cookie(_user("limits-staff", is_staff=True))
    # A rig's 1 MiB upload passes the limit: the view itself reads and judges it.
    answer = send(
        port,
        head("POST", "/api/recordings/", {**MULTIPART, "Authorization": f"Token {rig_token}"},
             length=multipart_length(MIB)),
        multipart_body(MIB),
    )  # fmt: skip
    assert answer.status not in (401, 413), answer
    assert answer.json()["error"] != "unauthorised"
    # A staff session's large form reaches the upload page (CSRF is its own check).
    answer = send(
        port, head("POST", "/recordings/upload/", {**MULTIPART, "Cookie": staff},
                   length=multipart_length(MIB)), multipart_body(MIB),
    )  # fmt: skip
    assert answer.status == 403 and b"CSRF" in answer.body
    # A jobs-API token may send 1 MiB of settings, not an upload.
    jobs = {"Authorization": f"Bearer {jobs_token}", "Content-Type": "application/json"}
    answer = send(port, head("POST", "/api/jobs/", jobs, length=200 * KIB), filler(200 * KIB))
    assert answer.status == 400 and answer.json()["error"] != "unauthorised"
    answer = send(port, head("POST", "/api/jobs/", jobs, length=2 * MIB), filler(2 * MIB))
    assert answer.status == 413 and "1.0 MiB" in answer.json()["message"]


def test_a_body_over_the_upload_limit_is_413_even_with_a_valid_token(small_limit_server, rig_token):
    port, _ = small_limit_server
    rig = {**MULTIPART, "Authorization": f"Token {rig_token}"}
    answer = send(port, head("POST", "/api/recordings/", rig, length=10 * MIB), filler(MIB))
    assert answer.status == 413 and "3.0 MiB" in answer.json()["message"]
    # Without a declared length, counted as it arrives and refused once past the limit.
    answer = send(
        port, head("POST", "/api/recordings/", rig, chunked=True), filler(5 * MIB, chunked=True)
    )
    assert answer.status == 413 and "3.0 MiB" in answer.json()["message"]


def test_a_chunked_body_without_credentials_stops_at_the_anonymous_limit(small_limit_server):
    port, _ = small_limit_server
    for extra in ({}, {"Authorization": "Token junk"}, {"Cookie": "sessionid=nope"}):
        answer = send(
            port, head("POST", "/api/recordings/", {**MULTIPART, **extra}, chunked=True),
            filler(4 * MIB, chunked=True),
        )  # fmt: skip
        assert answer.status == 401, (extra, answer)
    # Small chunked bodies still reach the view (here: the API's own 401 for no token).
    answer = send(
        port, head("POST", "/api/recordings/", MULTIPART, chunked=True),
        filler(10 * KIB, chunked=True),
    )  # fmt: skip
    assert answer.status == 401 and "Authorization: Token" in answer.json()["message"]


def test_a_lying_content_length_gets_no_more_than_it_declared(small_limit_server):
    port, _ = small_limit_server
    # Declares 10 bytes, sends 1 MiB: the rest is not a body but garbage where the next
    # request should be, answered 400 on a closed connection.
    answer = send(port, head("POST", "/api/recordings/", MULTIPART, length=10), filler(MIB))
    assert answer.status == 401  # the 10 bytes went to the view, which wants a token
    # Not a number, negative, or two different lengths: refused before anything is read.
    for bad in ("abc", "-5", "1e9"):
        raw = head("POST", "/api/recordings/", {**MULTIPART, "Content-Length": bad})
        answer = send(port, raw, filler(KIB))
        assert answer.status == 400, bad
    raw = head("POST", "/api/recordings/", {**MULTIPART, "Content-Length": "5"}, length=MIB)
    assert send(port, raw, filler(KIB)).status == 400
    # A length and chunking at once (request smuggling), or a coding other than chunked.
    raw = head("POST", "/api/recordings/", MULTIPART, length=10, chunked=True)
    assert send(port, raw, filler(KIB, chunked=True)).status == 400
    raw = head("POST", "/api/recordings/", {**MULTIPART, "Transfer-Encoding": "gzip, chunked"})
    assert send(port, raw, filler(KIB, chunked=True)).status == 400


def test_expect_100_continue_is_answered_only_once_the_body_is_wanted(
    small_limit_server, rig_token
):
    port, _ = small_limit_server
    expect = {**MULTIPART, "Expect": "100-continue"}
    refused = send(
        port, head("POST", "/api/recordings/", {**expect, "Authorization": "Token junk"},
                   length=MIB),
    )  # fmt: skip
    assert refused.status == 401 and refused.interim == []  # no invitation to send it
    wanted = send(
        port,
        head("POST", "/api/recordings/", {**expect, "Authorization": f"Token {rig_token}"},
             length=multipart_length(MIB)),
        multipart_body(MIB),
    )  # fmt: skip
    assert wanted.interim == [100] and wanted.status not in (401, 413)
