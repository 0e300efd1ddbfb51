"""Daphne, as ``errp serve`` and the test fixtures start it: Daphne's command line with the
changes that must hold whoever connects.

- **The server parses no body and holds no body.** Stock Daphne (Twisted) buffers a whole
  request body, and Twisted parses multipart / urlencoded bodies in memory, before the
  application runs: a made-up credential was enough to make a web process hold gigabytes.
  Here a request with a body starts the ASGI application as soon as its headers are in, and
  the body reaches the application chunk by chunk as it arrives (``more_body``), with flow
  control: past :data:`FLOW_PAUSE_BYTES` not yet taken by the application, the socket stops
  being read (TCP pushes back on the client) until the application asks for more. So the
  application decides, from the headers alone, whether a body is read at all:
  ``core.body_limits`` (ASGI middleware) checks the credential against the database before
  it reads a body larger than the anonymous limit. ``Expect: 100-continue`` is answered only
  when the application first asks for the body, so a well-behaved client sends nothing that
  is refused. A response sent before its request's body is complete closes the connection.
- **Slow clients are closed.** The request line and headers must be in within
  :data:`HEADER_TIMEOUT_S` of the connection (or of the previous response: that bounds an
  idle keep-alive too, closed without an answer when nothing of a request came); a body must arrive at :data:`BODY_MIN_RATE` bytes/s at least over
  each :data:`BODY_RATE_WINDOW_S`-second window (while the application is not itself holding
  it back), and a body of anonymous size (:data:`SMALL_BODY_BYTES`) within
  :data:`BODY_TIMEOUT_S`. Such a client gets a 408 and its connection is closed (aborted
  :data:`ABORT_AFTER_S` later if it does not read). Thousands of them cost a few kilobytes
  each and no thread: other pages do not wait on them.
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

import asyncio
import io
import json
import logging
import os
import re
import time
import weakref
from urllib.parse import unquote

from daphne import access, cli, http_protocol, server
from daphne.utils import HEADER_NAME_RE, INVALID_HEADER_VALUE_BYTES, parse_x_forwarded_for

logger = logging.getLogger(__name__)


def _env_float(name: str, default: float) -> float:
    return float(os.environ.get(name, default))


HEADER_TIMEOUT_S = _env_float("ERRP_HEADER_TIMEOUT_S", 15)
"""Seconds from a connection (or from the end of the previous response on it) until the
request line and every header must be in (env ``ERRP_HEADER_TIMEOUT_S``)."""
BODY_TIMEOUT_S = _env_float("ERRP_BODY_TIMEOUT_S", 30)
"""Seconds a body of at most :data:`SMALL_BODY_BYTES` may take to arrive in full
(env ``ERRP_BODY_TIMEOUT_S``)."""
BODY_MIN_RATE = _env_float("ERRP_BODY_MIN_RATE", 2048)
"""Bytes per second a body must at least arrive at, over each window (env
``ERRP_BODY_MIN_RATE``): far below any real link, far above a slowloris."""
BODY_RATE_WINDOW_S = _env_float("ERRP_BODY_RATE_WINDOW_S", 10)
"""Seconds over which :data:`BODY_MIN_RATE` is measured (env ``ERRP_BODY_RATE_WINDOW_S``)."""
SMALL_BODY_BYTES = 64 * 1024
"""A body this small must be in within :data:`BODY_TIMEOUT_S` (the anonymous body limit of
``core.body_limits``: login forms, consent clicks, records batches)."""
FLOW_PAUSE_BYTES = 256 * 1024
"""Body bytes handed to the application but not yet taken by it, past which the socket is no
longer read: the most body a request holds in this process's memory."""
ABORT_AFTER_S = 2.0
"""Seconds a closed slow client has to read its 408 before the connection is aborted."""
CHECK_EVERY_S = 1.0
"""How often the deadlines are checked: a slow client is closed at most this late."""

_QUERY_VALUE = re.compile(r'([?&][^=&\s#"]+)=[^&\s#"]*')


def redact_query(text: str) -> str:
    """``text`` with every ``name=value`` of a query string written ``name=-``."""
    return _QUERY_VALUE.sub(r"\1=-", text)


class RedactingAccessLog(access.AccessLogGenerator):
    """Daphne's access log, query values removed."""

    def write_entry(self, host, date, request, status=None, length=None, ident=None, user=None):
        super().write_entry(host, date, redact_query(request), status, length, ident, user)


def _close_with(transport, status: int, reason: str, code: str, message: str) -> None:
    """Write a JSON error straight to ``transport`` and close it (aborted if the peer does
    not read it within :data:`ABORT_AFTER_S`)."""
    from twisted.internet import reactor

    body = json.dumps({"error": code, "field": "", "message": message}).encode()
    head = (
        f"HTTP/1.1 {status} {reason}\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    ).encode()
    transport.write(head + body)
    transport.loseConnection()
    reactor.callLater(ABORT_AFTER_S, _abort, transport)


def _abort(transport) -> None:
    if getattr(transport, "connected", False):
        transport.abortConnection()


class _DiscardBody:
    """Transfer decoder of a connection whose response went out before its body was in."""

    def dataReceived(self, data: bytes) -> None:
        pass

    def noMoreData(self) -> None:
        pass


class BodyQueue(asyncio.Queue):
    """The application's ``receive`` queue of one HTTP request: tells the request when the
    application asks for a message and when it took one (flow control, 100-continue)."""

    def __init__(self, request) -> None:
        super().__init__()
        self._request = request

    async def get(self):
        wanted = getattr(self._request, "body_wanted", None)
        if wanted is not None:
            wanted()
        message = await super().get()
        taken = getattr(self._request, "body_taken", None)
        if taken is not None:
            taken(message)
        return message


class StreamingServer(server.Server):
    """Daphne's server, its HTTP requests given a :class:`BodyQueue`."""

    def create_application(self, protocol, scope):
        if not isinstance(protocol, StreamingWebRequest):
            return super().create_application(protocol, scope)
        from functools import partial

        assert "application_instance" not in self.connections[protocol]
        input_queue = BodyQueue(protocol)
        scope.setdefault("asgi", {"version": "3.0"})
        instance = self.application(
            scope=scope, receive=input_queue.get, send=partial(self.handle_reply, protocol)
        )
        if protocol not in self.connections:
            return None
        self.connections[protocol]["application_instance"] = asyncio.ensure_future(
            instance, loop=asyncio.get_event_loop()
        )
        return input_queue


class StreamingWebRequest(http_protocol.WebRequest):
    """Daphne's request, with the body streamed to the application as it arrives.

    A request without a body goes through Daphne unchanged (WebSocket upgrades included).
    A request with one starts its application in :meth:`gotLength` (headers complete) and
    never reaches Twisted's ``requestReceived``, where the form parsing is.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._parsePOSTFormSubmission = False  # never parse a body in the server
        self._streaming = False
        self._body_done = False
        self._discarding = False
        self._pending = 0
        self._paused = False
        self._expect_continue = False
        self._received = 0
        self._body_started = self._window_started = time.monotonic()
        self._window_bytes = 0

    # --- Twisted's callbacks ---------------------------------------------------------------

    def gotLength(self, length) -> None:
        channel = self.channel
        channel.errp_waiting_since = None  # the headers are in
        if length == 0:
            super().gotLength(length)
            return
        self._streaming = True
        self.content = io.BytesIO()  # stays empty: the body goes to the application
        expect = self.requestHeaders.getRawHeaders(b"expect") or []
        if any(value.lower() == b"100-continue" for value in expect):
            self.requestHeaders.removeHeader(b"expect")  # Twisted would answer it at once
            self._expect_continue = channel._version == b"HTTP/1.1"
        self.method, self.uri, self.clientproto = channel._command, channel._path, channel._version
        self.path = self.uri.split(b"?", 1)[0]
        self.args = {}
        self._body_started = self._window_started = time.monotonic()
        self._start_application()

    def handleContentChunk(self, data: bytes) -> None:
        if not self._streaming:
            super().handleContentChunk(data)
            return
        if self._discarding or self.finished or self.application_queue is None:
            return
        self._received += len(data)
        self._window_bytes += len(data)
        self._pending += len(data)
        self.application_queue.put_nowait({"type": "http.request", "body": data, "more_body": True})
        if self._pending > FLOW_PAUSE_BYTES and not self._paused:
            self._paused = True
            self.channel._networkProducer.pauseProducing()

    def requestReceived(self, command, path, version) -> None:
        if not self._streaming:
            super().requestReceived(command, path, version)  # no body: nothing to parse
            return
        self._body_done = True
        if self._discarding or self.finished or self.application_queue is None:
            return
        self.application_queue.put_nowait({"type": "http.request", "body": b"", "more_body": False})

    # --- the application's side ------------------------------------------------------------

    def body_wanted(self) -> None:
        """The application waits for a message: now is the time for ``100 Continue``."""
        if self._expect_continue and not self.finished and self.channel is not None:
            self._expect_continue = False
            self.channel.transport.write(b"HTTP/1.1 100 Continue\r\n\r\n")

    def body_taken(self, message: dict) -> None:
        """The application took ``message``: read the socket again once it has room."""
        self._pending -= len(message.get("body", b""))
        if self._paused and self._pending <= FLOW_PAUSE_BYTES // 2 and self.channel is not None:
            self._paused = False
            self._window_started, self._window_bytes = time.monotonic(), 0
            self.channel._networkProducer.resumeProducing()

    def handle_reply(self, message: dict) -> None:
        if (
            message.get("type") == "http.response.start"
            and self._streaming
            and not self._body_done
            and self.channel is not None
        ):
            # Answered before the body was in (a refusal): the rest of the body is never
            # read, so this connection cannot carry another request.
            self._discarding = True
            self._expect_continue = False
            self.channel.persistent = False
            self.channel._transferDecoder = _DiscardBody()
            message = {
                **message,
                "headers": [*message.get("headers", []), (b"connection", b"close")],
            }
        super().handle_reply(message)

    def finish(self) -> None:
        channel = self.channel
        if channel is not None and channel.persistent:
            # The next request on this connection has HEADER_TIMEOUT_S from now (set before
            # finishing: a pipelined request parsed during the finish clears it again).
            channel.errp_waiting_since = time.monotonic()
        if self._paused and channel is not None:
            self._paused = False
            channel._networkProducer.resumeProducing()
        super().finish()

    def check_body_deadline(self, now: float) -> None:
        """Close the connection if its body is overdue (called every :data:`CHECK_EVERY_S`)."""
        if not self._streaming or self._body_done or self.finished or self.channel is None:
            return
        if self._discarding:
            return
        if self._paused:  # the application holds the body back, not the client
            self._window_started, self._window_bytes = now, 0
            return
        declared = self.channel.length
        if declared is not None and declared <= SMALL_BODY_BYTES:
            if now - self._body_started > BODY_TIMEOUT_S:
                self._close_slow(f"the body did not arrive within {BODY_TIMEOUT_S:g} s")
        elif now - self._window_started >= BODY_RATE_WINDOW_S:
            if self._window_bytes < BODY_MIN_RATE * BODY_RATE_WINDOW_S:
                self._close_slow(
                    f"the body arrived slower than {BODY_MIN_RATE:g} bytes/s "
                    f"over {BODY_RATE_WINDOW_S:g} s"
                )
            else:
                self._window_started, self._window_bytes = now, 0

    # --- helpers -----------------------------------------------------------------------------

    def _close_slow(self, message: str) -> None:
        logger.info("closing a slow client %s: %s", self.client_addr, message)
        self._discarding = True
        channel = self.channel
        channel._transferDecoder = _DiscardBody()
        if self.application_queue is not None:
            self.application_queue.put_nowait({"type": "http.disconnect"})
        if self._response_started:
            channel.transport.loseConnection()
        else:
            _close_with(channel.transport, 408, "Request Timeout", "timeout", message)

    def _start_application(self) -> None:
        """Daphne's ``process`` for a request whose body is still to come (no WebSocket)."""
        try:
            self.request_start = time.time()
            for name, values in self.requestHeaders.getAllRawHeaders():
                if not HEADER_NAME_RE.fullmatch(name):
                    return self._refuse_early(400, "Bad Request", "invalid header name")
                for value in values:
                    if INVALID_HEADER_VALUE_BYTES.intersection(value):
                        return self._refuse_early(400, "Bad Request", "invalid header value")
            upgrade = self.requestHeaders.getRawHeaders(b"upgrade") or [b""]
            if upgrade[0].lower() == b"websocket":
                return self._refuse_early(400, "Bad Request", "a WebSocket upgrade has no body")
            if hasattr(self.client, "host") and hasattr(self.client, "port"):
                self.client_addr = [str(self.client.host), self.client.port]
                self.server_addr = [str(self.host.host), self.host.port]
            self.client_scheme = "https" if self.isSecure() else "http"
            if self.server.proxy_forwarded_address_header:
                self.client_addr, self.client_scheme = parse_x_forwarded_for(
                    self.requestHeaders,
                    self.server.proxy_forwarded_address_header,
                    self.server.proxy_forwarded_port_header,
                    self.server.proxy_forwarded_proto_header,
                    self.client_addr,
                    self.client_scheme,
                )
            try:
                self.path.decode("ascii")
                self.query_string = self.uri.split(b"?", 1)[1] if b"?" in self.uri else b""
                self.query_string.decode("ascii")
            except UnicodeDecodeError:
                self.path = b"/"
                return self._refuse_early(400, "Bad Request", "invalid characters in the URL")
            self.clean_headers = []
            self.root_path = self.server.root_path
            for name, values in self.requestHeaders.getAllRawHeaders():
                if b"_" in name:  # CVE-2015-0219, as Daphne
                    continue
                for value in values:
                    if name.lower() == b"daphne-root-path":
                        self.root_path = unquote(value.decode("ascii"))
                    else:
                        self.clean_headers.append((name.lower(), value))
            self.application_queue = self.server.create_application(
                self,
                {
                    "type": "http",
                    "http_version": self.clientproto.split(b"/")[-1].decode("ascii"),
                    "method": self.method.decode("ascii"),
                    "path": unquote(self.path.decode("ascii")),
                    "raw_path": self.path,
                    "root_path": self.root_path,
                    "scheme": self.client_scheme,
                    "query_string": self.query_string,
                    "headers": self.clean_headers,
                    "client": self.client_addr,
                    "server": self.server_addr,
                },
            )
        except Exception:
            logger.exception("could not start the application of a request")
            self._refuse_early(500, "Internal Server Error", "server error")

    def _refuse_early(self, status: int, reason: str, message: str) -> None:
        self._discarding = True
        self.channel._transferDecoder = _DiscardBody()
        self.channel.persistent = False
        _close_with(self.channel.transport, status, reason, "bad_request", message)


class StreamingHTTPFactory(http_protocol.HTTPFactory):
    """Daphne's HTTP factory with :class:`StreamingWebRequest` and the header deadline."""

    def __init__(self, server_) -> None:
        super().__init__(server_)
        self.timeOut = max(HEADER_TIMEOUT_S, BODY_RATE_WINDOW_S) * 2  # idle, a backstop
        self.channels: weakref.WeakSet = weakref.WeakSet()
        from twisted.internet import task

        self._deadlines = task.LoopingCall(self.check_deadlines)
        self._deadlines.start(CHECK_EVERY_S, now=False)

    def buildProtocol(self, addr):
        protocol = super().buildProtocol(addr)
        protocol.requestFactory = StreamingWebRequest
        channel = protocol._channel
        channel.errp_waiting_since = time.monotonic()
        self.channels.add(channel)
        return protocol

    def check_deadlines(self) -> None:
        """Close every connection whose headers or body are overdue."""
        from twisted.internet import reactor

        now = time.monotonic()
        for channel in list(self.channels):
            since = getattr(channel, "errp_waiting_since", None)
            transport = channel.transport
            if transport is None or not getattr(transport, "connected", False):
                continue
            for request in list(getattr(channel, "requests", ())):
                if isinstance(request, StreamingWebRequest):
                    request.check_body_deadline(now)
            if since is not None and now - since > HEADER_TIMEOUT_S:
                channel.errp_waiting_since = None
                if not channel.requests and not getattr(channel, "_buffer", b""):
                    # Nothing of a request yet (a silent or idle keep-alive connection):
                    # closed without an answer, as a client that reuses it expects.
                    transport.loseConnection()
                    reactor.callLater(ABORT_AFTER_S, _abort, transport)
                    continue
                logger.info("closing a client whose headers took over %g s", HEADER_TIMEOUT_S)
                _close_with(
                    transport, 408, "Request Timeout", "timeout",
                    f"the request's headers did not arrive within {HEADER_TIMEOUT_S:g} s",
                )  # fmt: skip


def install() -> None:
    """Put the streaming requests, the deadlines and the redacting access log into Daphne
    (idempotent)."""
    cli.AccessLogGenerator = RedactingAccessLog  # what Daphne's CLI instantiates
    cli.CommandLineInterface.server_class = StreamingServer
    server.HTTPFactory = StreamingHTTPFactory  # what Server.run instantiates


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
