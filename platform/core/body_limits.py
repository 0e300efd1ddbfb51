"""Request bodies: credentials before bodies (ASGI middleware, in front of every HTTP app).

The web server (``errp.web_server``) hands a body to the application as it arrives and reads
no more of it than the application asks for, so the decision is taken here, from the headers,
before a byte of the body is read:

- a body of at most ``ANONYMOUS_MAX_BODY_BYTES`` (a login form, a consent click, a records
  batch) goes through, counted;
- a larger one is read only after its credential has been checked against the database:
  an active rig's token (``Authorization: Token``), an active staff member's jobs-API token
  (``Token`` or ``Bearer``), or a session cookie whose session is valid, unexpired and of an
  active staff user. Each credential has its own body limit (an upload's for a rig or staff,
  the jobs API's for its tokens). A declared length over the limit is 413 at once; a body
  without a declared length (chunked) is counted and refused the moment it passes it;
- no credential, or one that is not valid: 401, and the body is never read;
- the database cannot answer the check (locked, down): 503 with ``Retry-After``.

Past this middleware Django reads a body into a spooled temporary file
(``FILE_UPLOAD_MAX_MEMORY_SIZE`` in memory, the rest on disk) and the participant API keeps
only its batch limit: no body is held whole in memory.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from importlib import import_module
from types import SimpleNamespace

from channels.db import database_sync_to_async
from django.conf import settings
from django.db import DatabaseError
from django.http.cookie import parse_cookie

from core.api_edge import error_body

logger = logging.getLogger(__name__)

UPLOAD_OVERHEAD_BYTES = 1024**2
"""Multipart fields and boundaries around an uploaded file."""


@dataclass(frozen=True)
class BodyCredential:
    """A checked credential and the largest body it may send.

    Attributes
    ----------
    kind : str
        ``rig``, ``jobs_api`` or ``staff_session``.
    limit : int
        Largest body, in bytes.
    """

    kind: str
    limit: int


def anonymous_limit() -> int:
    """Largest body a request without a checked credential may send."""
    return int(getattr(settings, "ANONYMOUS_MAX_BODY_BYTES", 64 * 1024))


def upload_limit() -> int:
    """Largest body of a rig or a staff member: the upload limit plus multipart fields."""
    return int(settings.RECORDINGS_MAX_UPLOAD_BYTES) + UPLOAD_OVERHEAD_BYTES


def jobs_api_limit() -> int:
    """Largest body of a jobs-API token (a job's settings are small)."""
    return int(getattr(settings, "JOBS_API_MAX_BODY_BYTES", 1024**2))


def largest_limit() -> int:
    """Largest body any credential may send: a declared length above is 413 at once."""
    return max(anonymous_limit(), upload_limit(), jobs_api_limit())


def presented_credentials(headers: dict[bytes, bytes]) -> tuple[str, str]:
    """The bearer token and the session key a request presents (``""`` when absent)."""
    token = ""
    authorization = headers.get(b"authorization", b"").decode("latin-1").strip()
    scheme, _, value = authorization.partition(" ")
    if scheme.lower() in ("token", "bearer"):
        token = value.strip()
    session_key = ""
    cookie = headers.get(b"cookie", b"").decode("latin-1")
    if cookie:
        session_key = parse_cookie(cookie).get(settings.SESSION_COOKIE_NAME, "")
    return token, session_key


def check_body_credential(*, token: str, session_key: str) -> BodyCredential | None:
    """The credential among ``token`` and ``session_key`` that the database confirms.

    A token is looked up as a rig's and as a jobs-API token (both stored as SHA-256);
    a session must load, be unexpired, and belong to an active staff user whose password
    has not changed since (Django's own session hash check). Reads only.

    Raises
    ------
    django.db.DatabaseError
        The database cannot answer (the caller answers 503).
    """
    if token and len(token) <= 256:
        from jobs.selectors import is_active_staff_api_token
        from recordings.selectors import is_active_rig_token

        if is_active_rig_token(token=token):
            return BodyCredential("rig", upload_limit())
        if is_active_staff_api_token(token=token):
            return BodyCredential("jobs_api", jobs_api_limit())
    if session_key and len(session_key) <= 256:
        from django.contrib.auth import get_user

        engine = import_module(settings.SESSION_ENGINE)
        user = get_user(SimpleNamespace(session=engine.SessionStore(session_key)))
        if user.is_authenticated and user.is_active and user.is_staff:
            return BodyCredential("staff_session", upload_limit())
    return None


_check_in_thread = database_sync_to_async(check_body_credential, thread_sensitive=False)


def _json(status: int, code: str, message: str) -> tuple[int, bytes]:
    return status, json.dumps(error_body(code, message)).encode()


def _mib(limit: int) -> str:
    return f"{limit / 1024**2:.1f} MiB"


def too_large(limit: int) -> tuple[int, bytes]:
    return _json(413, "too_large", f"the request body is larger than {_mib(limit)}")


def unauthorised(sent: bool) -> tuple[int, bytes]:
    what = "the one sent is not valid" if sent else "none was sent"
    return _json(
        401,
        "unauthorised",
        f"a request body over {anonymous_limit() // 1024} KiB needs a valid credential "
        "('Authorization: Token <rig token>', a jobs-API token, or a staff session): "
        f"{what}",
    )


async def send_json(send, answer: tuple[int, bytes], headers: tuple = ()) -> None:
    status, body = answer
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                *headers,
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class BodyLimitMiddleware:
    """ASGI middleware: the body limits above, decided before the body is read.

    Parameters
    ----------
    app
        The ASGI app behind.
    open_paths : sequence of (re.Pattern, int), optional
        Paths whose callers have no credential this middleware can check (the participant
        API: a participant's token is checked by its handler) with the largest body they
        may send: a body up to that size goes through counted, a larger one is 413, never
        a request for a credential.
    """

    def __init__(self, app, open_paths=()) -> None:
        self.app = app
        self.open_paths = tuple(open_paths)

    def _open_limit(self, path: str) -> int | None:
        for pattern, limit in self.open_paths:
            if pattern.match(path):
                return max(int(limit), anonymous_limit())
        return None

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        raw_length = headers.get(b"content-length")
        chunked = b"chunked" in headers.get(b"transfer-encoding", b"").lower()
        declared = None
        if raw_length is not None:
            if not raw_length.strip().isdigit():
                return await send_json(
                    send, _json(400, "bad_request", "Content-Length is not a number")
                )
            declared = int(raw_length)
        if declared is None and not chunked:
            return await self.app(scope, receive, send)  # no body
        open_limit = self._open_limit(scope.get("path", ""))
        if open_limit is not None:
            if declared is not None and declared > open_limit:
                return await send_json(send, too_large(open_limit))
            return await self._counted(
                scope, receive, send, open_limit, refusal=too_large(open_limit)
            )
        limit = anonymous_limit()
        if declared is not None and declared <= limit:
            return await self._counted(scope, receive, send, limit, refusal=too_large(limit))
        if declared is not None and declared > largest_limit():
            return await send_json(send, too_large(largest_limit()))
        token, session_key = presented_credentials(headers)
        sent = bool(headers.get(b"authorization") or session_key)
        credential = None
        if sent:
            try:
                credential = await _check_in_thread(token=token, session_key=session_key)
            except DatabaseError as error:
                logger.warning("body credential check: the database did not answer (%s)", error)
                return await send_json(
                    send,
                    _json(503, "unavailable", "the database is busy: retry in a few seconds"),
                    headers=((b"retry-after", b"5"),),
                )
        if credential is None:
            if declared is not None:
                return await send_json(send, unauthorised(sent))
            return await self._counted(scope, receive, send, limit, refusal=unauthorised(sent))
        if declared is not None and declared > credential.limit:
            return await send_json(send, too_large(credential.limit))
        return await self._counted(
            scope, receive, send, credential.limit, refusal=too_large(credential.limit)
        )

    async def _counted(self, scope, receive, send, limit: int, *, refusal) -> None:
        """Run the app with a body that may not pass ``limit`` bytes; past it the app gets
        a disconnect and the client ``refusal``."""
        state = SimpleNamespace(received=0, over=False, started=False)

        async def counted_receive():
            if state.over:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                state.received += len(message.get("body", b""))
                if state.received > limit:
                    state.over = True
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message):
            if state.over:
                return  # the refusal below answers
            if message["type"] == "http.response.start":
                state.started = True
            await send(message)

        await self.app(scope, counted_receive, guarded_send)
        if state.over and not state.started:
            await send_json(send, refusal)
