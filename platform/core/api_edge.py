"""The edge every JSON API of the platform shares: the rig API (:mod:`recordings.api`), the
jobs API (:mod:`jobs.api`) and the participant API (:mod:`studies.api`).

- **One error body**: ``{"error": code, "field": name, "detail": text, "message": text,
  ...extra}`` with a 4xx/5xx status and ``Cache-Control: no-store``. ``error`` is a stable
  code, ``field`` the field at fault (``""`` if none), ``detail`` the text for a person;
  ``message`` carries the same text for the rig and jobs clients written against it
  (``errp upload`` reads it), and the browser study reads ``error`` and ``detail``.
  :func:`api_error` builds it; no API module writes an error ``JsonResponse`` itself
  (``tests/architecture/test_api_edge.py``).
- **One reading of the token**: :func:`authorization` parses the ``Authorization`` header
  (``Scheme token``), and only the header: a token in the query string would be written to
  every access log and browser history, so it is never read. :func:`hash_token` is what
  the database keeps of a token (a rig's, a jobs-API token's).
- **One "come back later"**: :func:`too_many_requests` (429) and :func:`unavailable` (503),
  both with ``Retry-After`` in the header and ``retry_after`` in the body.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from django.http import JsonResponse

MAX_TOKEN_CHARS = 256
"""A longer credential is no token of ours: refused without a look-up."""


def hash_token(token: str) -> str:
    """What the database stores of a token: its SHA-256, in hex.

    Parameters
    ----------
    token : str
        A rig token or a jobs-API token, in clear text.

    Returns
    -------
    str
        64 hex digits. Tokens are random 256-bit strings, so no salt or key derivation is
        needed.
    """
    return hashlib.sha256(token.encode()).hexdigest()


def error_body(code: str, detail: str, /, *, field: str = "", **extra) -> dict:
    """The one error body (see the module docstring); ``extra`` adds fields (``retry_after``,
    ``status``, ``recording`` ...) and never replaces the four above."""
    return {**extra, "error": code, "field": field, "detail": detail, "message": detail}


def api_error(
    http_status: int, code: str, detail: str, /, *, field: str = "", **extra
) -> JsonResponse:
    """The JSON error answer of every API: :func:`error_body` with ``http_status``."""
    response = JsonResponse(error_body(code, detail, field=field, **extra), status=http_status)
    response["Cache-Control"] = "no-store"
    return response


def _retry_later(http_status: int, code: str, detail: str, retry_after: int) -> JsonResponse:
    seconds = max(1, int(retry_after))
    response = api_error(http_status, code, detail, retry_after=seconds)
    response["Retry-After"] = str(seconds)
    return response


def too_many_requests(retry_after: int, detail: str) -> JsonResponse:
    """429 ``rate_limited``: the caller is past its limit; ``retry_after`` seconds to wait."""
    return _retry_later(429, "rate_limited", detail, retry_after)


def unavailable(retry_after: int, detail: str, *, code: str = "unavailable") -> JsonResponse:
    """503: the server cannot answer now (a busy database ...); retry in ``retry_after`` s."""
    return _retry_later(503, code, detail, retry_after)


@dataclass(frozen=True)
class Authorization:
    """A parsed ``Authorization`` header: its scheme (lower case) and credential. ``token``
    is ``""`` when the header is malformed (no credential, or one over
    :data:`MAX_TOKEN_CHARS`)."""

    scheme: str
    token: str


def authorization(request) -> Authorization | None:
    """The request's ``Authorization`` header parsed, or None when it sends none. The query
    string and cookies are never read for a token."""
    header = request.headers.get("Authorization", "")
    if not header:
        return None
    scheme, _, token = header.strip().partition(" ")
    token = token.strip()
    if len(token) > MAX_TOKEN_CHARS:
        token = ""
    return Authorization(scheme=scheme.lower(), token=token)


def bearer_token(request, *, schemes: tuple[str, ...] = ("bearer",)) -> str:
    """The credential of an ``Authorization: <scheme> <token>`` header whose scheme is one
    of ``schemes`` (lower case), else ``""`` (no header, another scheme, malformed)."""
    parsed = authorization(request)
    if parsed is None or parsed.scheme not in schemes:
        return ""
    return parsed.token
