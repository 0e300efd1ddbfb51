"""Daphne, as ``errp serve`` and the test fixtures start it: Daphne's command line with two
changes that must hold whoever connects.

- **Bodies are refused before they are read.** Daphne (Twisted) buffers a whole request body
  before the application sees it, so a view's check comes too late: an anonymous 100 MB POST
  would cost memory and temp files before its 401. Here the decision is taken when the headers
  have arrived: a body larger than :data:`MAX_BODY_BYTES` (the upload limit plus multipart
  overhead) is answered 413, and a body over :data:`ANONYMOUS_MAX_BODY_BYTES` from a caller
  with neither an ``Authorization`` header nor a session cookie 401, both as JSON, and the
  connection closed; nothing is buffered or written to disk. A body without a length
  (chunked) is counted as it arrives and refused the same way the moment it passes the limit.
- **The access log keeps no query-string values.** Study links carry crowd-worker ids
  (``PROLIFIC_PID``, ``workerId``, ...), never stored in the clear; every access-log line has
  its query values replaced by ``-`` (the names stay, so a log still says which link was used).

Once its reactor runs (the app imported, the socket listening), the process beats in Redis
(``errp.web_registry``, when ``REDIS_URL`` is set): that is how ``errp serve`` knows a new
web process can answer and how ``/healthz`` and the workers page list every web process.

    python -m errp.web_server -b 127.0.0.1 -p 8000 config.asgi:application
    python -m errp.web_server --fd 5 config.asgi:application   # a socket made by errp serve
"""

from __future__ import annotations

import json
import os
import re

from daphne import access, cli, http_protocol

MAX_BODY_BYTES = int(os.environ.get("ERRP_MAX_UPLOAD_MB", "2048")) * 1024**2 + 1024**2
"""Largest body any request may have: the recording upload limit (``ERRP_MAX_UPLOAD_MB``, as
``RECORDINGS_MAX_UPLOAD_BYTES``) plus 1 MiB of multipart fields."""
ANONYMOUS_MAX_BODY_BYTES = 64 * 1024
"""Largest body of a request that carries no credentials (a login form, a consent click)."""
SESSION_COOKIE = os.environ.get("ERRP_SESSION_COOKIE_NAME", "sessionid").encode()

_QUERY_VALUE = re.compile(r'([?&][^=&\s#"]+)=[^&\s#"]*')


def redact_query(text: str) -> str:
    """``text`` with every ``name=value`` of a query string written ``name=-``."""
    return _QUERY_VALUE.sub(r"\1=-", text)


class RedactingAccessLog(access.AccessLogGenerator):
    """Daphne's access log, query values removed."""

    def write_entry(self, host, date, request, status=None, length=None, ident=None, user=None):
        super().write_entry(host, date, redact_query(request), status, length, ident, user)


class _Discard:
    """Where the body of a refused request goes (nowhere)."""

    def write(self, data: bytes) -> None:
        pass

    def seek(self, *args) -> None:
        pass

    def read(self, *args) -> bytes:
        return b""

    def close(self) -> None:
        pass


class _Counted:
    """A request body file that refuses the request once more than ``limit`` bytes arrived."""

    def __init__(self, request, inner, limit: int) -> None:
        self.request, self.inner, self.limit, self.size = request, inner, limit, 0

    def write(self, data: bytes) -> None:
        self.size += len(data)
        if self.size > self.limit:
            _refuse_too_large(self.request, self.limit)
            return
        self.inner.write(data)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def _has_credentials(request) -> bool:
    headers = request.requestHeaders
    if headers.hasHeader(b"authorization"):
        return True
    return any(SESSION_COOKIE + b"=" in c for c in headers.getRawHeaders(b"cookie") or [])


def _refuse(request, status: int, reason: str, code: str, message: str) -> None:
    """Answer at once with a JSON error and close the connection; the body is discarded."""
    if getattr(request, "_errp_refused", False):
        return
    request._errp_refused = True
    old = request.content
    request.content = _Discard()
    if isinstance(old, _Counted):
        old.inner.close()
    elif old is not None and not isinstance(old, _Discard):
        old.close()
    body = json.dumps({"error": code, "field": "", "message": message}).encode()
    head = (
        f"HTTP/1.1 {status} {reason}\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    ).encode()
    transport = request.channel.transport
    transport.write(head + body)
    transport.loseConnection()


def _refuse_too_large(request, limit: int) -> None:
    _refuse(
        request, 413, "Payload Too Large", "too_large",
        f"the request body is larger than {limit / 1024**2:.1f} MiB",
    )  # fmt: skip


_daphne_got_length = http_protocol.WebRequest.gotLength
_daphne_request_received = http_protocol.WebRequest.requestReceived


def _got_length(self, length) -> None:
    limit = MAX_BODY_BYTES if _has_credentials(self) else ANONYMOUS_MAX_BODY_BYTES
    if length is not None and length > limit:
        if limit == ANONYMOUS_MAX_BODY_BYTES and length <= MAX_BODY_BYTES:
            _refuse(
                self, 401, "Unauthorized", "unauthorised",
                "send credentials ('Authorization: Token <rig token>', a staff session) "
                "before a body of this size",
            )  # fmt: skip
        else:
            _refuse_too_large(self, limit)
        return
    _daphne_got_length(self, length)
    if length is None:  # chunked: counted as it arrives
        self.content = _Counted(self, self.content, limit)


def _request_received(self, command, path, version) -> None:
    if getattr(self, "_errp_refused", False):
        return  # answered already; the application never sees it
    if isinstance(self.content, _Counted):
        self.content = self.content.inner
    _daphne_request_received(self, command, path, version)


def install() -> None:
    """Put the body limits and the redacting access log into Daphne (idempotent)."""
    cli.AccessLogGenerator = RedactingAccessLog  # what Daphne's CLI instantiates
    http_protocol.WebRequest.gotLength = _got_length
    http_protocol.WebRequest.requestReceived = _request_received


def main() -> None:
    install()
    redis_url = os.environ.get("REDIS_URL")
    if redis_url:
        from twisted.internet import reactor  # Daphne's asyncio reactor, installed by cli

        from errp.web_registry import start_heartbeat

        name = os.environ.get("ERRP_WEB_NAME", "web")
        listen = os.environ.get("ERRP_WEB_LISTEN", "")
        reactor.callWhenRunning(start_heartbeat, redis_url, name=name, listen=listen)
    cli.CommandLineInterface.entrypoint()


if __name__ == "__main__":
    main()
