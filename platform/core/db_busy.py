"""The answer while the database cannot answer: 503 with ``Retry-After``, never an HTML 500.

SQLite says "database is locked" when a writer holds it past the connection's timeout;
PostgreSQL refuses connections while it restarts, and the pool gives up after its timeout.
Either is a moment to retry, not a server bug, and a client must be told so in its own
terms: JSON (``{"error": "unavailable", ...}``) on API paths and for callers that ask for
JSON, a page in the site's style for people. This is the site's ``handler500``: Django calls
it for an exception anywhere in the request (view or middleware, the session saved after a
login included), so no path is left out; any other exception gets Django's own 500.
"""

from __future__ import annotations

import logging
import sys

from django.db import OperationalError
from django.http import HttpResponse
from django.template.loader import render_to_string
from django.views.defaults import server_error as django_server_error

from core.api_edge import unavailable

logger = logging.getLogger(__name__)

RETRY_AFTER_S = 5
"""Seconds a client is asked to wait before trying again."""


def is_database_unavailable(error: BaseException | None) -> bool:
    """Whether ``error`` (or what caused it) says the database cannot answer right now."""
    seen = 0
    while error is not None and seen < 5:
        if isinstance(error, OperationalError):
            return True
        if type(error).__name__ in ("PoolTimeout", "TooManyRequests"):  # psycopg_pool
            return True
        error, seen = error.__cause__ or error.__context__, seen + 1
    return False


def wants_json(request) -> bool:
    """API paths, and callers that ask for JSON rather than a page."""
    path = request.path
    if path.startswith("/api/") or "/api/" in path:
        return True
    accept = request.headers.get("Accept", "")
    return "application/json" in accept and "text/html" not in accept


def database_unavailable(request) -> HttpResponse:
    """503 + ``Retry-After``: JSON for :func:`wants_json` callers, a styled page otherwise
    (a template of its own that reads nothing from the database: no user, no session)."""
    message = f"the database is busy: retry in {RETRY_AFTER_S} s"
    if wants_json(request):
        return unavailable(RETRY_AFTER_S, message)
    page = render_to_string("core/unavailable.html", {"retry_after": RETRY_AFTER_S})
    response = HttpResponse(page, status=503)
    response["Retry-After"] = str(RETRY_AFTER_S)
    response["Cache-Control"] = "no-store"
    return response


def server_error(request, *args, **kwargs) -> HttpResponse:
    """``handler500``: :func:`database_unavailable` when the database could not answer,
    Django's own 500 otherwise."""
    error = sys.exc_info()[1]
    if is_database_unavailable(error):
        logger.warning("%s %s: database unavailable (%s)", request.method, request.path, error)
        return database_unavailable(request)
    return django_server_error(request, *args, **kwargs)
