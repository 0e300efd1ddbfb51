"""A request body is refused before it is read when it is too large, or large and without
credentials: real Daphne (as ``errp serve`` starts it), hostile clients on raw sockets."""

from __future__ import annotations

import json
import socket
import tempfile
import time
from pathlib import Path

import pytest

from errp.processes import free_port, web_process

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def _send(port: int, head: str, body_bytes: int, *, chunked: bool = False) -> tuple[int, dict]:
    """Send ``head`` and at most ``body_bytes`` of body, then wait (10 s at most) for the
    answer. A server that reads the whole declared body before answering does not answer."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    sock.sendall(head.encode())
    piece = b"x" * 65536
    sent = 0
    try:
        while sent < body_bytes:
            data = piece[: min(len(piece), body_bytes - sent)]
            if chunked:
                data = f"{len(data):x}\r\n".encode() + data + b"\r\n"
            sock.sendall(data)
            sent += len(piece)
    except (BrokenPipeError, ConnectionResetError):
        pass  # refused while sending: what a 413 / 401 before the body looks like
    answer = b""
    try:
        while chunk := sock.recv(65536):
            answer += chunk
    except (ConnectionResetError, TimeoutError):
        pass
    sock.close()
    assert answer, "no answer: the server waited for the rest of the body"
    head_text, _, body = answer.partition(b"\r\n\r\n")
    status = int(head_text.split()[1])
    return status, json.loads(body or b"{}")


def _server(env, folder):
    port = free_port()
    return port, web_process(port, folder, env).start(timeout=60)


@pytest.fixture(scope="module")
def small_limit_server(process_env, tmp_path_factory):
    port, process = _server(
        {**process_env, "ERRP_MAX_UPLOAD_MB": "2"}, tmp_path_factory.mktemp("web")
    )
    yield port, process
    process.stop()


@pytest.fixture(scope="module")
def default_server(process_env, tmp_path_factory):
    port, process = _server(process_env, tmp_path_factory.mktemp("web-default"))
    yield port, process
    process.stop()


def _temp_files() -> set[Path]:
    return {p for p in Path(tempfile.gettempdir()).iterdir() if p.is_file()}


def test_an_anonymous_large_body_is_refused_before_it_is_read(default_server):
    port, process = default_server
    pid = process.popen.pid
    rss_before, files_before = _rss_mb(pid), _temp_files()
    head = (
        "POST /api/recordings/ HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        "Content-Type: multipart/form-data; boundary=x\r\nContent-Length: 104857600\r\n\r\n"
    )
    status, body = _send(port, head, 1024 * 1024)  # 1 MiB of the 100 MiB declared
    assert status == 401 and body["error"] == "unauthorised"
    time.sleep(0.5)
    assert _rss_mb(pid) - rss_before < 30  # nothing of the 100 MB was kept
    assert _temp_files() <= files_before  # and nothing written to the temp folder


def test_a_body_over_the_upload_limit_is_413_even_with_a_token(small_limit_server):
    port, _ = small_limit_server
    head = (
        "POST /api/recordings/ HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Token abc\r\n"
        f"Content-Type: multipart/form-data; boundary=x\r\nContent-Length: {10 * 1024**2}\r\n\r\n"
    )
    status, body = _send(port, head, 1024**2)
    assert status == 413 and body["error"] == "too_large" and "3.0 MiB" in body["message"]


def test_a_chunked_body_is_counted_as_it_arrives(small_limit_server):
    port, _ = small_limit_server
    head = (
        "POST /api/recordings/ HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n"
        "Content-Type: multipart/form-data; boundary=x\r\n\r\n"
    )
    status, body = _send(port, head, 8 * 1024**2, chunked=True)
    assert status == 413 and body["error"] == "too_large"


def test_small_and_credentialed_requests_still_reach_the_platform(small_limit_server):
    port, _ = small_limit_server
    head = (
        "POST /api/recordings/ HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 10\r\n"
        "Content-Type: application/x-www-form-urlencoded\r\nConnection: close\r\n\r\n"
    )
    status, body = _send(port, head, 10)
    assert status == 401 and "Authorization: Token" in body["message"]  # the view's own 401
    head = head.replace("Content-Length: 10", f"Content-Length: {200 * 1024}").replace(
        "Host: 127.0.0.1\r\n", "Host: 127.0.0.1\r\nAuthorization: Token not-a-real-one\r\n"
    )
    status, body = _send(port, head, 200 * 1024)
    assert status == 401 and body["message"].startswith("send 'Authorization")  # the view read it
