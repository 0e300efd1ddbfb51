"""The participant API's own handler (``config.participant_asgi``), through real Daphne: it
answers the API, keeps Django's host check and security headers, and leaves every other path
to the full middleware chain."""

import http.client
import json

import pytest

pytestmark = pytest.mark.integration


def _request(base: str, method: str, path: str, headers: dict, body: bytes = b""):
    host, port = base.removeprefix("http://").split(":")
    connection = http.client.HTTPConnection(host, int(port), timeout=30)
    connection.request(method, path, body=body, headers=headers)
    reply = connection.getresponse()
    return reply, reply.read()


def test_the_api_paths_and_only_they_take_the_participant_handler():
    from django.urls import reverse

    from config.participant_asgi import PARTICIPANT_API

    for name in ("api-session", "api-records", "api-complete"):
        assert PARTICIPANT_API.match(reverse(f"studies:{name}", kwargs={"slug": "demo"}))
    for path in ("/study/demo/", "/study/demo/consent/", "/api/recordings/", "/jobs/"):
        assert not PARTICIPANT_API.match(path), path


@pytest.mark.django_db(transaction=True)
def test_the_api_answers_with_security_headers_and_no_cookie(daphne_server):
    reply, body = _request(
        daphne_server, "POST", "/study/demo/api/records",
        {"Authorization": "Bearer not-a-token", "Content-Type": "application/json"},
        json.dumps({"batch": 1, "records": []}).encode(),
    )  # fmt: skip
    assert reply.status == 401 and json.loads(body)["error"] == "unknown_token"
    assert reply.getheader("X-Content-Type-Options") == "nosniff"
    assert reply.getheader("Referrer-Policy") == "same-origin"
    assert reply.getheader("Set-Cookie") is None
    assert reply.getheader("Server-Timing", "").startswith("app;dur=")


@pytest.mark.django_db(transaction=True)
def test_a_host_outside_allowed_hosts_is_refused_by_the_api_too(daphne_server):
    reply, body = _request(
        daphne_server, "GET", "/study/demo/api/session",
        {"Host": "evil.example", "Authorization": "Bearer x"},
    )  # fmt: skip
    assert reply.status == 400 and json.loads(body)["error"] == "bad_host"


@pytest.mark.django_db(transaction=True)
def test_other_pages_keep_the_whole_middleware_chain(daphne_server):
    reply, _ = _request(daphne_server, "GET", "/", {})
    assert reply.status == 200
    assert "default-src 'self'" in reply.getheader("Content-Security-Policy", "")  # core.security
    assert reply.getheader("X-Frame-Options") == "DENY"  # XFrameOptionsMiddleware
    reply, _ = _request(daphne_server, "GET", "/jobs/", {})
    assert reply.status == 302  # staff only: the auth middleware ran
