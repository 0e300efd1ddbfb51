"""Hostile HTTP against a real web process (``errp.web_server`` as ``errp serve`` starts it):
bodies behind made-up credentials, and slow clients. Each attack with the variants an
attacker tries next; status, answer text and the web process's peak memory asserted.

Bodies are generated as they are sent (the test holds 64 KiB of them at a time); every
socket is on loopback; the slow clients are a bounded few hundred, for a few seconds.
"""

from __future__ import annotations

import contextlib
import selectors
import socket
import threading
import time
import urllib.request

import pytest

from errp.processes import free_port, web_process
from tests.hostile.http_raw import (
    filler,
    head,
    multipart_body,
    multipart_length,
    peak_rss_mb,
    rss_mb,
    send,
)

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

MB, MIB = 1000**2, 1024**2
BIG = 200 * MB
HEADER_TIMEOUT_S, BODY_TIMEOUT_S, RATE_WINDOW_S, MIN_RATE = 2, 3, 2, 4096


@pytest.fixture(scope="module")
def web(process_env, tmp_path_factory):
    """One web process with the production limits and short slow-client deadlines."""
    port = free_port()
    env = {
        **process_env,
        "ERRP_HEADER_TIMEOUT_S": str(HEADER_TIMEOUT_S),
        "ERRP_BODY_TIMEOUT_S": str(BODY_TIMEOUT_S),
        "ERRP_BODY_RATE_WINDOW_S": str(RATE_WINDOW_S),
        "ERRP_BODY_MIN_RATE": str(MIN_RATE),
    }
    process = web_process(port, tmp_path_factory.mktemp("hostile-web"), env).start(timeout=60)
    yield port, process
    process.stop()


def _page_time(port: int) -> float:
    started = time.monotonic()
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as reply:
        assert reply.status == 200
        reply.read()
    return time.monotonic() - started


# --- bodies behind made-up credentials --------------------------------------------------


@pytest.mark.parametrize(
    "credential, framing",
    [
        ({"Authorization": "Token junk"}, "multipart"),
        ({"Authorization": "Bearer junk"}, "urlencoded"),
        ({"Authorization": "Token errpj_" + "x" * 43}, "raw"),
        ({"Cookie": "sessionid=0123456789abcdefghijklmnopqrstuv"}, "multipart"),
        ({"Authorization": "Token junk"}, "chunked"),
    ],
    ids=["token-multipart", "bearer-urlencoded", "jobs-token-raw", "session", "chunked"],
)
def test_a_200_mb_post_with_a_made_up_credential_costs_the_server_nothing(web, credential, framing):
    port, process = web
    before = rss_mb(process.pid)
    types = {
        "multipart": "multipart/form-data; boundary=errpbound",
        "urlencoded": "application/x-www-form-urlencoded",
        "raw": "application/octet-stream",
        "chunked": "multipart/form-data; boundary=errpbound",
    }
    headers = {**credential, "Content-Type": types[framing]}
    if framing == "chunked":
        request = head("POST", "/api/recordings/", headers, chunked=True)
        body = filler(BIG, chunked=True)
    elif framing == "multipart":
        request = head("POST", "/api/recordings/", headers, length=multipart_length(BIG))
        body = multipart_body(BIG)
    else:
        request = head("POST", "/api/recordings/", headers, length=BIG)
        body = filler(BIG)
    pages = []
    sender = threading.Thread(target=lambda: pages.append(send(port, request, body)))
    sender.start()
    page_seconds = _page_time(port)  # other pages are not stalled meanwhile
    sender.join(60)
    answer = pages[0]
    assert answer.status == 401, answer
    assert answer.json()["message"].startswith(
        "a request body over 64 KiB needs a valid credential"
    ) and answer.json()["message"].endswith("the one sent is not valid")
    assert page_seconds < 3
    grown = peak_rss_mb(process.pid) - before
    assert grown <= 150, f"the web process grew {grown:.0f} MB"


def test_a_genuine_upload_is_streamed_not_held(web):
    """A rig's real token and a 100 MB body: the server takes it all, and its memory stays
    flat (the body goes to the application as it arrives, which spools it to disk)."""
    from recordings.services import rig_create_token

    port, process = web
    token = rig_create_token(name="hostile-http-rig")[1]
    before = rss_mb(process.pid)
    size = 100 * MB
    answer = send(
        port,
        head("POST", "/api/recordings/", {
            "Authorization": f"Token {token}",
            "Content-Type": "multipart/form-data; boundary=errpbound",
        }, length=multipart_length(size)),
        multipart_body(size),
        timeout=120,
    )  # fmt: skip
    assert answer.status not in (401, 413, 408), answer  # the view read and judged it
    grown = peak_rss_mb(process.pid) - before
    assert grown <= 150, f"the web process grew {grown:.0f} MB for a {size // MB} MB upload"


@pytest.mark.parametrize(
    "size, chunked, status",
    [(100 * 1024, False, None), (100 * 1024, True, None), (300 * 1024, False, 413),
     (300 * 1024, True, 413)],
    ids=["batch-100k", "batch-100k-chunked", "batch-300k", "batch-300k-chunked"],
)  # fmt: skip
def test_a_records_batch_is_bounded_by_the_batch_limit_not_by_a_credential(
    web, size, chunked, status
):
    """The participant API's callers carry a participant token, which its own handler
    checks: a batch up to ``STUDIES_MAX_BATCH_BYTES`` (256 KiB) reaches the handler (here
    its own 401 for a token that opens no session), a larger one is 413,
    never a request for a rig or staff credential."""
    port, _ = web
    headers = {"Authorization": "Bearer made-up", "Content-Type": "application/json"}
    path = "/study/no-such-study/api/records"
    if chunked:
        answer = send(port, head("POST", path, headers, chunked=True), filler(size, chunked=True))
    else:
        answer = send(port, head("POST", path, headers, length=size), filler(size))
    if status is None:
        assert answer.status == 401, answer
        assert answer.json()["error"] == "unknown_token"  # the handler's own answer
    else:
        assert answer.status == status, answer
        assert answer.json()["error"] == "too_large"


# --- slow clients -----------------------------------------------------------------------


def _slow_clients(port: int, count: int, opening: bytes) -> list[socket.socket]:
    """``count`` connections that have sent ``opening`` (non-blocking from then on)."""
    sockets = []
    for _ in range(count):
        sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        sock.sendall(opening)
        sock.setblocking(False)
        sockets.append(sock)
    return sockets


def _watch(sockets, drip: bytes, every_s: float, limit_s: float) -> dict:
    """Send ``drip`` on every open socket each ``every_s`` s for at most ``limit_s`` s;
    returns per socket the seconds until the server closed it and what it answered."""
    started = time.monotonic()
    closed: dict = {}
    got: dict = {id(s): b"" for s in sockets}
    chooser = selectors.DefaultSelector()
    for sock in sockets:
        chooser.register(sock, selectors.EVENT_READ)
    next_drip = started + every_s
    while len(closed) < len(sockets) and time.monotonic() - started < limit_s:
        for key, _ in chooser.select(timeout=0.1):
            sock = key.fileobj
            try:
                data = sock.recv(4096)
            except (ConnectionResetError, BlockingIOError):
                data = b""
            if data:
                got[id(sock)] += data
                continue
            closed[id(sock)] = time.monotonic() - started
            chooser.unregister(sock)
        if drip and time.monotonic() >= next_drip:
            next_drip += every_s
            for sock in sockets:
                if id(sock) not in closed:
                    with contextlib.suppress(OSError):
                        sock.send(drip)
    for sock in sockets:
        sock.close()
    return {"closed": closed, "got": got, "count": len(sockets)}


@pytest.mark.parametrize(
    "opening, drip, text",
    [
        (b"", b"", ""),  # connects, sends nothing: closed without an answer
        (b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n", b"X-a: b\r\n", "headers did not arrive"),
        (b"GET /", b"a", "headers did not arrive"),  # the request line itself, byte by byte
        (
            b"POST /accounts/login/ HTTP/1.1\r\nHost: x\r\nContent-Length: 5000\r\n\r\n",
            b"a=",
            "the body did not arrive within",
        ),  # fmt: skip
    ],
    ids=["silent", "slow-headers", "slow-request-line", "slow-small-body"],
)
def test_slow_clients_are_closed_in_bounded_time_and_others_are_served(web, opening, drip, text):
    port, _ = web
    sockets = _slow_clients(port, 150, opening)
    results = {}
    watcher = threading.Thread(
        target=lambda: results.update(_watch(sockets, drip, 0.5, limit_s=15))
    )
    watcher.start()
    time.sleep(0.5)
    page_seconds = [_page_time(port) for _ in range(3)]  # while 150 of them hang on
    watcher.join(30)
    assert max(page_seconds) < 2, page_seconds
    closed = results["closed"]
    assert len(closed) == results["count"], f"{results['count'] - len(closed)} still open"
    deadline = max(HEADER_TIMEOUT_S, BODY_TIMEOUT_S) + 1 + 2.5  # + check period + abort grace
    assert max(closed.values()) < deadline, max(closed.values())
    answers = [g for g in results["got"].values() if g]
    if not text:
        assert answers == []
        return
    assert len(answers) == results["count"]
    assert all(b" 408 " in g.split(b"\r\n")[0] and text.encode() in g for g in answers)


def test_a_slow_upload_with_a_valid_token_is_closed_too(web):
    """A credential lifts the size limit, not the rate: an upload dripping below
    ``ERRP_BODY_MIN_RATE`` is closed after one measuring window."""
    from recordings.services import rig_create_token

    port, _ = web
    token = rig_create_token(name="hostile-http-slow-rig")[1]
    opening = head("POST", "/api/recordings/", {
        "Authorization": f"Token {token}",
        "Content-Type": "multipart/form-data; boundary=errpbound",
    }, length=10 * MIB)  # fmt: skip
    sockets = _slow_clients(port, 20, opening + b"x" * 1000)
    results = _watch(sockets, b"x" * 100, 0.5, limit_s=15)
    assert len(results["closed"]) == 20
    assert max(results["closed"].values()) < RATE_WINDOW_S * 2 + 1 + 2.5
    answers = [g for g in results["got"].values() if g]
    assert answers and all(b"slower than 4096 bytes/s" in g for g in answers)


# --- a database that cannot answer -------------------------------------------------------


@pytest.fixture(scope="module")
def impatient_web(process_env, tmp_path_factory):
    """A web process whose SQLite connections wait 0.5 s for a lock (20 s by default)."""
    port = free_port()
    env = {**process_env, "ERRP_SQLITE_TIMEOUT_S": "0.5"}
    process = web_process(port, tmp_path_factory.mktemp("impatient-web"), env).start(timeout=60)
    yield port, process
    process.stop()


def _hold_sqlite(how: str):
    """Hold the test database the way a stuck writer would: a write transaction that has
    begun (``BEGIN IMMEDIATE``), or one that has begun EXCLUSIVE and written."""
    import sqlite3

    from django.conf import settings
    from django.db import connection

    if connection.vendor != "sqlite":
        pytest.skip("PostgreSQL has no database-wide write lock to hold")
    name = str(settings.DATABASES["default"]["NAME"])
    holder = sqlite3.connect(name, isolation_level=None)
    if how == "immediate":
        holder.execute("BEGIN IMMEDIATE")
    else:
        holder.execute("BEGIN EXCLUSIVE")
        holder.execute("UPDATE django_session SET expire_date = expire_date")
    return lambda: (holder.execute("ROLLBACK"), holder.close())


@pytest.mark.parametrize("how", ["immediate", "exclusive-written"])
def test_a_locked_database_is_a_503_with_retry_after_not_an_html_500(impatient_web, how):
    from django.contrib.auth import get_user_model

    from jobs.services import api_token_create
    from recordings.services import rig_create_token

    port, _ = impatient_web
    rig = rig_create_token(name="locked-db-rig")[1]
    staff = get_user_model().objects.create_user("locked-db-staff", password="pw", is_staff=True)
    jobs = api_token_create(user=staff, name="locked")[1]
    login_page = send(port, head("GET", "/accounts/login/", {"Connection": "close"}))
    csrf = login_page.headers["set-cookie"].split("csrftoken=")[1].split(";")[0]
    form = f"csrfmiddlewaretoken={csrf}&username=locked-db-staff&password=pw".encode()
    release = _hold_sqlite(how)
    try:
        answers = {
            "rig API": send(port, head("POST", "/api/recordings/", {
                "Authorization": f"Token {rig}",
                "Content-Type": "multipart/form-data; boundary=errpbound",
            }, length=multipart_length(10)), multipart_body(10)),
            "jobs API": send(port, head("POST", "/api/jobs/", {
                "Authorization": f"Token {jobs}", "Content-Type": "application/json",
            }, length=2), [b"{}"]),
            "staff login": send(port, head("POST", "/accounts/login/", {
                "Cookie": f"csrftoken={csrf}", "Referer": f"http://127.0.0.1:{port}/",
                "Content-Type": "application/x-www-form-urlencoded",
            }, length=len(form)), [form]),
            "login from a script": send(port, head("POST", "/accounts/login/", {
                "Cookie": f"csrftoken={csrf}", "Referer": f"http://127.0.0.1:{port}/",
                "Content-Type": "application/x-www-form-urlencoded",
                "Accept": "application/json",
            }, length=len(form)), [form]),
        }  # fmt: skip
    finally:
        release()
    for what, answer in answers.items():
        assert answer.status == 503 and answer.headers.get("retry-after") == "5", (what, answer)
    for api in ("rig API", "jobs API", "login from a script"):
        assert answers[api].headers["content-type"] == "application/json"
        assert answers[api].json() == {
            "error": "unavailable", "field": "",
            "detail": "the database is busy: retry in 5 s",
            "message": "the database is busy: retry in 5 s", "retry_after": 5,
        }  # fmt: skip
    page = answers["staff login"]
    assert page.headers["content-type"].startswith("text/html")
    assert b"<h1>Busy for a moment</h1>" in page.body and b"errp.css" in page.body
    # Once the lock is gone the same login goes through.
    after = send(port, head("POST", "/accounts/login/", {
        "Cookie": f"csrftoken={csrf}", "Referer": f"http://127.0.0.1:{port}/",
        "Content-Type": "application/x-www-form-urlencoded",
    }, length=len(form)), [form])  # fmt: skip
    assert after.status == 302


# --- anonymous WebSockets -----------------------------------------------------------------

PER_ADDRESS, TOTAL = 5, 8


@pytest.fixture(scope="module")
def ws_web(process_env, tmp_path_factory):
    port = free_port()
    env = {
        **process_env,
        "ERRP_WS_ANONYMOUS_PER_ADDRESS": str(PER_ADDRESS),
        "ERRP_WS_ANONYMOUS_TOTAL": str(TOTAL),
    }
    process = web_process(port, tmp_path_factory.mktemp("ws-web"), env).start(timeout=60)
    yield port, process
    process.stop()


def _websocket(
    port: int,
    path: str = "/ws/clock/",
    source: str = "127.0.0.1",
    cookie: str = "",
    forwarded_for: str = "",
):
    """A raw WebSocket handshake from ``source`` (any 127/8 address is this machine); returns
    the HTTP status and the socket (kept open by the caller)."""
    import base64
    import os

    sock = socket.create_connection(("127.0.0.1", port), timeout=10, source_address=(source, 0))
    key = base64.b64encode(os.urandom(16)).decode()
    lines = [
        f"GET {path} HTTP/1.1", f"Host: 127.0.0.1:{port}", "Upgrade: websocket",
        "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13",
        f"Origin: http://127.0.0.1:{port}",
    ]  # fmt: skip
    if cookie:
        lines.append(f"Cookie: {cookie}")
    if forwarded_for:
        lines.append(f"X-Forwarded-For: {forwarded_for}")
    sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
    answer = b""
    while b"\r\n\r\n" not in answer:
        chunk = sock.recv(4096)
        if not chunk:
            break
        answer += chunk
    return int(answer.split()[1]), sock


def test_anonymous_websockets_are_bounded_per_address_and_per_process(ws_web):
    from errp.testing import staff_session_cookie
    from jobs.models import Job

    port, _ = ws_web
    held = []
    try:
        for _ in range(PER_ADDRESS):
            status, sock = _websocket(port)
            held.append(sock)
            assert status == 101
        status, refused = _websocket(port)  # one more from the same address
        refused.close()
        assert status == 403
        # A made-up X-Forwarded-For (no trusted proxy is configured) is not a new address.
        status, refused = _websocket(port, forwarded_for="203.0.113.7")
        refused.close()
        assert status == 403
        # Other addresses have their own count, up to the process's total.
        statuses = []
        for source in ("127.0.0.2", "127.0.0.3", "127.0.0.4", "127.0.0.5"):
            status, sock = _websocket(port, source=source)
            statuses.append(status)
            held.append(sock)
        assert statuses == [101, 101, 101, 403]  # 5 + 3 = TOTAL
        # Staff are not counted: the job-progress socket opens past the anonymous total.
        job = Job.objects.create(kind="diagnostic", settings={})
        status, sock = _websocket(
            port, f"/ws/jobs/{job.pk}/", cookie=staff_session_cookie("ws-staff")
        )
        held.append(sock)
        assert status == 101
        # A closed connection gives its place back.
        held.pop(0).close()
        time.sleep(0.5)
        status, sock = _websocket(port)
        held.append(sock)
        assert status == 101
    finally:
        for sock in held:
            sock.close()


def test_an_idle_keep_alive_connection_is_closed_silently(web):
    """After an answer, a kept-alive connection has the header deadline again: one that
    sends nothing more is closed without a word (a client reusing it expects just that)."""
    from tests.hostile.http_raw import read_answer

    port, _ = web
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(head("GET", "/"))
        first = read_answer(sock)
        assert first is not None and first.status == 200
        started = time.monotonic()
        assert sock.recv(1) == b""  # closed by the server, nothing sent
        assert HEADER_TIMEOUT_S - 0.5 < time.monotonic() - started < HEADER_TIMEOUT_S + 2.5
