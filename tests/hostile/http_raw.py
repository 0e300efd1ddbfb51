"""A raw HTTP/1.1 client for hostile requests: what a browser or ``requests`` would never
send (lying lengths, bodies after a refusal, one byte a second), on loopback sockets."""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

PIECE = b"x" * 65536


@dataclass
class Answer:
    """What came back: the status, the headers (lower-case names), the body, and whether the
    server closed the connection."""

    status: int
    headers: dict[str, str] = field(default_factory=dict)
    body: bytes = b""
    interim: list[int] = field(default_factory=list)  # 1xx statuses before the answer

    def json(self) -> dict:
        return json.loads(self.content() or b"{}")

    def content(self) -> bytes:
        """The body with a chunked transfer coding taken off."""
        if "chunked" not in self.headers.get("transfer-encoding", "").lower():
            return self.body
        content, rest = b"", self.body
        while rest:
            size_line, _, rest = rest.partition(b"\r\n")
            size = int(size_line.split(b";")[0] or b"0", 16)
            if size == 0:
                break
            content, rest = content + rest[:size], rest[size + 2 :]
        return content


def head(
    method: str,
    path: str,
    headers: dict[str, str] | None = None,
    *,
    length: int | None = None,
    chunked: bool = False,
) -> bytes:
    """A request head: ``Content-Length: length`` or ``Transfer-Encoding: chunked``."""
    lines = [f"{method} {path} HTTP/1.1", "Host: 127.0.0.1"]
    for name, value in (headers or {}).items():
        lines.append(f"{name}: {value}")
    if length is not None:
        lines.append(f"Content-Length: {length}")
    if chunked:
        lines.append("Transfer-Encoding: chunked")
    return ("\r\n".join(lines) + "\r\n\r\n").encode()


def filler(size: int, *, chunked: bool = False) -> Iterator[bytes]:
    """``size`` bytes of body, 64 KiB at a time (never held whole), chunk-framed if asked."""
    sent = 0
    while sent < size:
        data = PIECE[: min(len(PIECE), size - sent)]
        sent += len(data)
        yield f"{len(data):x}\r\n".encode() + data + b"\r\n" if chunked else data
    if chunked:
        yield b"0\r\n\r\n"


def _multipart_frame(boundary: str) -> tuple[bytes, bytes]:
    top = (
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="a.edf"\r\n'
        "Content-Type: application/octet-stream\r\n\r\n"
    ).encode()
    return top, f"\r\n--{boundary}--\r\n".encode()


def multipart_length(size: int, boundary: str = "errpbound") -> int:
    """The exact length of :func:`multipart_body` for a file part of ``size`` bytes."""
    top, tail = _multipart_frame(boundary)
    return len(top) + size + len(tail)


def multipart_body(size: int, boundary: str = "errpbound") -> Iterator[bytes]:
    """A multipart/form-data body with one file part of ``size`` bytes, generated."""
    top, tail = _multipart_frame(boundary)
    yield top
    yield from filler(size)
    yield tail


def read_answer(sock: socket.socket, timeout: float = 15.0) -> Answer | None:
    """Read one answer (after any 1xx); None when the connection closed with nothing."""
    sock.settimeout(timeout)
    data = b""
    interim = []
    deadline = time.monotonic() + timeout
    while True:
        try:
            chunk = sock.recv(65536)
        except (ConnectionResetError, TimeoutError, OSError):
            chunk = b""
        if chunk:
            data += chunk
        while data.startswith(b"HTTP/1.1 1") and b"\r\n\r\n" in data:
            first, _, data = data.partition(b"\r\n\r\n")
            interim.append(int(first.split()[1]))
        if b"\r\n\r\n" in data:
            top, _, rest = data.partition(b"\r\n\r\n")
            lines = top.decode("latin-1").split("\r\n")
            headers = {}
            for line in lines[1:]:
                name, _, value = line.partition(":")
                headers[name.strip().lower()] = value.strip()
            want = int(headers.get("content-length", "-1"))
            if want >= 0 and len(rest) >= want:
                return Answer(int(lines[0].split()[1]), headers, rest[:want], interim)
            if want < 0 and not chunk:
                return Answer(int(lines[0].split()[1]), headers, rest, interim)
        if not chunk:
            if data:
                raise AssertionError(f"a partial answer: {data[:300]!r}")
            return None
        if time.monotonic() > deadline:
            raise AssertionError("no complete answer in time")


def send(
    port: int,
    request_head: bytes,
    body: Iterable[bytes] = (),
    *,
    timeout: float = 15.0,
) -> Answer:
    """Send the head, then the body for as long as the server takes it, then read the answer.

    A server that answers without reading the body closes the connection: the sending stops
    there (broken pipe / reset), and the answer already sent is read.
    """
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        sock.sendall(request_head)
        try:
            for data in body:
                sock.sendall(data)
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            pass  # refused while sending: what a refusal before the body looks like
        answer = read_answer(sock, timeout)
    assert answer is not None, "no answer: the server closed the connection without one"
    return answer


def rss_mb(pid: int) -> float:
    """Resident memory of ``pid`` now, in MB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def peak_rss_mb(pid: int) -> float:
    """Peak resident memory of ``pid`` since it started (``VmHWM``), in MB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")
