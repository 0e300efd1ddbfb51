"""The participant API's own ASGI handler: the hot path of a crowd study, one thread hop a
request and none of the middleware chain the rest of the site needs.

Every participant sends a batch of records every few seconds (``/study/<slug>/api/...``).
Django's own ASGI handler costs several times what a batch's database work does: it runs
the ``request_started`` signal, the view and the ``request_finished`` signal each in a
thread of a per-request executor (a new thread every request), and a middleware chain with
any sync-only member (WhiteNoise, every ``MiddlewareMixin``) adds hops of its own
(``benchmarks/bench_records_path.py`` measures both). The participant API uses none of that
chain: no cookies, sessions, CSRF (bearer tokens; ``studies.api``), users, messages, static
files or HTML. So this handler reads the body on the event loop, then does everything else
in **one** call on a thread of its own pool: the signals (so database connections are
checked out and back exactly as Django does it), the ``Host`` check against
``ALLOWED_HOSTS`` (what ``CommonMiddleware`` checks first), ``SecurityMiddleware``'s HTTPS
redirect and headers, and the view itself, with Django's conversion of an uncaught error
into a 400/403/404/500 (``response_for_exception``), answered as JSON like every other
reply of the API (``_json_only``: a script never gets an HTML error page). The views are the same functions the URL map names (``studies.api``), with
their decorators: the database gate, method checks, ``Server-Timing``.

Every other path goes to Django's usual handler.
"""

from __future__ import annotations

import asyncio
import re
from concurrent.futures import ThreadPoolExecutor
from io import BytesIO

from django.conf import settings
from django.core import signals
from django.core.exceptions import DisallowedHost
from django.core.handlers.asgi import ASGIRequest
from django.core.handlers.exception import response_for_exception
from django.middleware.security import SecurityMiddleware
from django.urls import set_urlconf
from django.urls.resolvers import RoutePattern

from core.api_edge import api_error
from studies.urls import PARTICIPANT_API_ROUTE, PARTICIPANT_API_VIEWS

PARTICIPANT_API = re.compile(
    "^/"
    + RoutePattern(PARTICIPANT_API_ROUTE + "<slug:endpoint>", is_endpoint=True).regex.pattern[1:]
)
"""Paths the participant handler serves: every path under ``studies.urls``'
``PARTICIPANT_API_ROUTE`` (its endpoints ``PARTICIPANT_API_VIEWS``; another gets a JSON 404)."""


def _not_found(request, **kwargs):
    return api_error(404, "not_found", "no such participant API")


class ParticipantAPIHandler:
    """ASGI app for :data:`PARTICIPANT_API` paths: body on the event loop, the rest in one
    call on a thread of a pool larger than the database gate (waiting requests wait at the
    gate and get its 503, not in the pool's queue). Page loads (views gated with
    ``db_gate(arrival=True)``: the session's state) have a pool of their own: while hundreds
    of them wait in the arrival lane, batches still find a thread."""

    def __init__(self) -> None:
        views = PARTICIPANT_API_VIEWS
        self._views = {name: _secured(view) for name, view in views.items()}
        self._arrivals = {name for name, view in views.items() if getattr(view, "arrival", False)}
        self._not_found = _secured(_not_found)
        gate = int(settings.STUDIES_DB_CONCURRENCY)
        self._pool = ThreadPoolExecutor(4 * gate + 4, thread_name_prefix="participant-api")
        self._arrival_pool = ThreadPoolExecutor(64, thread_name_prefix="participant-arrival")

    async def __call__(self, scope, receive, send) -> None:
        match = PARTICIPANT_API.match(scope["path"])
        body = await _read_body(receive, limit=int(settings.STUDIES_MAX_BATCH_BYTES) + 1)
        if body is None:  # the client went away mid-body
            return
        loop = asyncio.get_running_loop()
        endpoint = match["endpoint"]
        pool = self._arrival_pool if endpoint in self._arrivals else self._pool
        response = await loop.run_in_executor(
            pool, self._respond, scope, body, endpoint, match["slug"]
        )
        await _send_response(response, send)

    def _respond(self, scope, body: bytes, endpoint: str, slug: str):
        """What Django's handler does for one request, in this one thread."""
        set_urlconf(settings.ROOT_URLCONF)
        signals.request_started.send(sender=self.__class__, scope=scope)
        try:
            try:
                request = ASGIRequest(scope, BytesIO(body))
            except Exception:  # noqa: BLE001 - a request line or headers Django cannot read
                return api_error(400, "bad_request", "the request cannot be read")
            try:
                response = self._views.get(endpoint, self._not_found)(request, slug=slug)
            except Exception as exc:  # noqa: BLE001 - Django's own 400/403/404/500 answers
                response = response_for_exception(request, exc)
            return _json_only(response)
        finally:
            signals.request_finished.send(sender=self.__class__)


def _json_only(response):
    """``response`` if it is JSON, else a JSON error with its status and headers (a 405 of
    ``require_POST``, Django's HTML 400/500 for an uncaught error): the participant API
    answers JSON whatever happens, and never shows a server error page to a script."""
    if response.get("Content-Type", "").startswith("application/json") or (
        300 <= response.status_code < 400  # SecurityMiddleware's HTTPS redirect
    ):
        return response
    status = response.status_code
    code = {400: "bad_request", 403: "forbidden", 404: "not_found", 405: "method_not_allowed"}
    detail = "the server could not answer this request" if status >= 500 else response.reason_phrase
    replaced = api_error(
        status, code.get(status, "server_error" if status >= 500 else "client_error"), detail
    )
    for name, value in response.items():  # Allow, Retry-After, the security headers
        if name.lower() not in ("content-type", "content-length"):
            replaced[name] = value
    replaced["Cache-Control"] = "no-store"
    response.close()
    return replaced


def _secured(view):
    """``view`` behind the ``Host`` check and ``SecurityMiddleware`` (neither does I/O)."""
    security = SecurityMiddleware(view)

    def secured(request, **kwargs):
        try:
            request.get_host()  # raises on a Host outside ALLOWED_HOSTS
        except DisallowedHost:
            return api_error(400, "bad_host", "this host name is not served here")
        redirect = security.process_request(request)
        if redirect is not None:
            return redirect
        return security.process_response(request, view(request, **kwargs))

    return secured


async def _read_body(receive, *, limit: int) -> bytes | None:
    """The request's body, or its first ``limit`` bytes when longer (the view answers 413 on
    the length; nothing past the limit is kept). None when the client disconnected."""
    chunks, size = [], 0
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            return None
        chunk = message.get("body", b"")
        if size < limit:
            chunks.append(chunk[: limit - size])
        size += len(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks)


async def _send_response(response, send) -> None:
    headers = [
        (name.encode("latin-1"), str(value).encode("latin-1")) for name, value in response.items()
    ]
    for cookie in response.cookies.values():
        headers.append((b"Set-Cookie", cookie.output(header="").encode("ascii").strip()))
    await send({"type": "http.response.start", "status": response.status_code, "headers": headers})
    await send({"type": "http.response.body", "body": response.content})
    response.close()


def route_participant_api(django_app, participant_app=None):
    """An ASGI app sending participant API requests to ``participant_app`` (a
    :class:`ParticipantAPIHandler` by default) and everything else to ``django_app``."""
    participant_app = participant_app or ParticipantAPIHandler()

    async def app(scope, receive, send):
        if scope["type"] == "http" and PARTICIPANT_API.match(scope.get("path", "")):
            return await participant_app(scope, receive, send)
        return await django_app(scope, receive, send)

    return app
