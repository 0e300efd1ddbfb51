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
    from studies.urls import PARTICIPANT_API_VIEWS

    assert set(PARTICIPANT_API_VIEWS) == {"session", "records", "complete"}
    for name in PARTICIPANT_API_VIEWS:
        assert PARTICIPANT_API.match(reverse(f"studies:api-{name}", kwargs={"slug": "demo"}))
    for path in ("/study/demo/", "/study/demo/consent/", "/api/recordings/", "/jobs/"):
        assert not PARTICIPANT_API.match(path), path
    # what a client might try to slip past the handler's match (and so past its body limit)
    for path in (
        "/study/demo/api/records\n",  # `$` would match before a final newline
        "/study/demo/api/records/",
        "//study/demo/api/records",
        "/study/demo/api/records/../session",
        "/study/de mo/api/records",
    ):
        assert not PARTICIPANT_API.match(path), repr(path)


def test_the_participant_handler_serves_the_urls_views():
    """One table of endpoints: the handler's views are the URLconf's (no second list)."""
    from django.urls import resolve

    from config.participant_asgi import ParticipantAPIHandler
    from studies.urls import PARTICIPANT_API_VIEWS

    handler = ParticipantAPIHandler()
    assert set(handler._views) == set(PARTICIPANT_API_VIEWS)
    for name, view in PARTICIPANT_API_VIEWS.items():
        assert resolve(f"/study/demo/api/{name}").func is view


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


def _call(method: str, path: str, headers: list, body: bytes = b"", *, chunks: int = 1):
    """One request through ``config.asgi.application`` in this process (no server)."""
    import asyncio

    from config.asgi import application

    scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": method,
        "scheme": "http", "path": path, "raw_path": path.encode(), "root_path": "",
        "query_string": b"", "client": ("127.0.0.1", 40000), "server": ("127.0.0.1", 8000),
        "headers": [(b"host", b"127.0.0.1"), *headers],
    }  # fmt: skip
    size = max(1, len(body) // chunks)
    parts = [body[i : i + size] for i in range(0, len(body), size)] or [b""]
    messages = [
        {"type": "http.request", "body": part, "more_body": i < len(parts) - 1}
        for i, part in enumerate(parts)
    ]
    sent = []

    async def receive():
        return messages.pop(0) if messages else {"type": "http.disconnect"}

    async def send(message):
        sent.append(message)

    asyncio.run(application(scope, receive, send))
    body = b"".join(m.get("body", b"") for m in sent[1:])
    return sent[0]["status"], dict(sent[0]["headers"]), json.loads(body) if body else None


@pytest.mark.django_db(transaction=True)
def test_the_handler_answers_in_json_for_every_refusal(started, settings):
    """Unknown endpoint 404, wrong method 405, a chunked body past the batch limit 413
    (nothing past the limit kept), a bad Host 400: each as JSON, with the security headers."""
    _, token = started
    bearer = [
        (b"authorization", f"Bearer {token}".encode()),
        (b"content-type", b"application/json"),
    ]
    status, headers, answer = _call("GET", "/study/small/api/nothing", bearer)
    assert status == 404 and answer["error"] == "not_found"
    assert headers[b"X-Content-Type-Options"] == b"nosniff"
    for other in ("Records", "records-v2", "session_"):  # endpoints of any slug shape
        status, _, answer = _call("POST", f"/study/small/api/{other}", bearer, b"{}")
        assert (status, answer["error"]) == (404, "not_found"), other
    status, _, _ = _call("GET", "/study/small/api/records", bearer)
    assert status == 405
    settings.STUDIES_MAX_BATCH_BYTES = 1000
    huge = json.dumps({"batch": 1, "records": ["x" * 5000]}).encode()
    status, _, answer = _call("POST", "/study/small/api/records", bearer, huge, chunks=7)
    assert status == 413 and answer["field"] == "body"
    status, _, answer = _call(
        "GET", "/study/small/api/session", [(b"host", b"evil.example"), *bearer]
    )
    assert status == 400 and answer["error"] == "bad_host"


def test_page_loads_run_on_a_pool_of_their_own():
    """The session's state is a page load (it waits in the arrival lane): it gets its own
    threads, so a burst of page loads waiting there cannot take every thread from batches."""
    from config.participant_asgi import ParticipantAPIHandler

    handler = ParticipantAPIHandler()
    assert handler._arrivals == {"session"}
    assert handler._arrival_pool is not handler._pool
