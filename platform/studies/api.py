"""The participant API: JSON over HTTPS, authorised by the session's bearer token.

``GET  /study/<slug>/api/session``   the session's plan, settings and what the server holds
``POST /study/<slug>/api/records``   a batch ``{"batch": n, "records": [...]}``
``POST /study/<slug>/api/complete``  close the session once everything is held

The token reaches only its own session, and only within its study. There are no cookies, so
cross-site requests carry no credentials and the API needs no CSRF token (a page elsewhere
cannot set the ``Authorization`` header without a CORS preflight, which is never granted).
Errors are the JSON body of :mod:`core.api_edge` (``{"error": code, "field": name, "detail":
text, ...}``: the page reads ``error`` and ``detail``) with a 4xx status; 429 and 503 carry
``Retry-After``.
"""

from __future__ import annotations

import time
from functools import wraps

from django.conf import settings
from django.http import JsonResponse
from django.views.decorators.cache import never_cache
from django.views.decorators.csrf import csrf_exempt
from django.views.decorators.http import require_GET, require_POST

from core.api_edge import api_error, bearer_token, too_many_requests
from core.ratelimit import caller_address
from studies import ratelimit, selectors, services
from studies.db_gate import db_gate
from studies.keys import token_hash
from studies.models import StudySession
from studies.validation import PayloadError, parse_batch, parse_json_body


def server_timing(view):
    """Add ``Server-Timing: app;dur=<ms>``: the server's time for the request, waiting for
    the database gate included (for load tests and DevTools)."""

    @wraps(view)
    def wrapped(request, *args, **kwargs):
        started = time.perf_counter()
        response = view(request, *args, **kwargs)
        response["Server-Timing"] = f"app;dur={(time.perf_counter() - started) * 1000:.2f}"
        return response

    return wrapped


def _authorise(request, slug: str, *, with_plan: bool = True) -> StudySession | JsonResponse:
    """The token's session, or the JSON answer why not: 429 past the limit per address
    (generous: a room behind one NAT shares one) or per token, 401 for no or a wrong token."""
    verdict = ratelimit.hit("api_address", caller_address(request))
    if not verdict.allowed:
        return too_many_requests(
            verdict.retry_after, "too many requests from this address; retry later"
        )
    token = bearer_token(request)  # 'Authorization: Bearer ...' only, never the query string
    if not token:
        return api_error(401, "no_token", "send the session token as 'Authorization: Bearer ...'")
    verdict = ratelimit.hit("api", token_hash(token)[:32])
    if not verdict.allowed:
        return too_many_requests(verdict.retry_after, "too many requests; retry later")
    session = selectors.session_for_token_in(slug=slug, token=token, with_plan=with_plan)
    if session is None:
        return api_error(401, "unknown_token", "this token opens no session of this study")
    return session


def _ok(data: dict) -> JsonResponse:
    response = JsonResponse(data)
    response["Cache-Control"] = "no-store"
    return response


@never_cache
@require_GET
@server_timing
@db_gate(json=True, arrival=True)  # every page load asks for the session's state
def session_view(request, slug: str):
    session = _authorise(request, slug)
    if isinstance(session, JsonResponse):
        return session
    if services.session_expire_if_stale(session=session):
        return api_error(
            410,
            "session_expired",
            "the resume window of this session has passed",
            status=session.status,
        )
    services.session_touch(session=session, resumed=request.GET.get("resume") == "1")
    return _ok(selectors.session_state(session))


@csrf_exempt
@require_POST
@server_timing
@db_gate(json=True)
def records_view(request, slug: str):
    session = _authorise(request, slug, with_plan=False)  # the plan: selectors.plan_index
    if isinstance(session, JsonResponse):
        return session
    length = int(request.headers.get("Content-Length") or 0)
    if length > settings.STUDIES_MAX_BATCH_BYTES:
        return api_error(
            413,
            "too_large",
            f"a batch may hold at most {settings.STUDIES_MAX_BATCH_BYTES} bytes",
            field="body",
        )
    media_type = (request.content_type or "").strip().lower()
    charset = (request.content_params or {}).get("charset", "utf-8").strip().lower()
    if media_type != "application/json" or charset not in ("utf-8", "utf8"):
        return api_error(
            415,
            "unsupported_media_type",
            "send 'Content-Type: application/json' (UTF-8), not "
            f"{request.headers.get('Content-Type', 'none')!r}"[:200],
            field="body",
        )
    body = request.body
    if len(body) > settings.STUDIES_MAX_BATCH_BYTES:
        return api_error(413, "too_large", "the batch is too large", field="body")
    try:
        payload = parse_json_body(body)
    except PayloadError as exc:
        code = "invalid_json" if exc.field == "body" else "invalid"
        return api_error(400, code, exc.message, field=exc.field)
    try:
        batch, records = parse_batch(payload)
        result = services.records_ingest(session=session, batch=batch, records=records)
    except PayloadError as exc:
        return api_error(400, "invalid", exc.message, field=exc.field)
    except services.SessionClosed as exc:
        return api_error(409, "session_closed", str(exc), status=exc.status)
    except services.TooManyBatches as exc:
        return api_error(409, "too_many_batches", str(exc), field="batch", budget=exc.budget)
    return _ok(result.as_dict())


@csrf_exempt
@require_POST
@server_timing
@db_gate(json=True)
def complete_view(request, slug: str):
    session = _authorise(request, slug)
    if isinstance(session, JsonResponse):
        return session
    try:
        session = services.session_complete(session=session)
    except services.Incomplete as exc:
        return api_error(
            409,
            "incomplete",
            str(exc),
            missing_moves=exc.missing_moves,
            missing_surveys=exc.missing_surveys,
        )
    except services.SessionClosed as exc:
        return api_error(409, "session_closed", str(exc), status=exc.status)
    except services.Implausible as exc:
        # No completion code; the reasons are for staff (a bot learns nothing from them).
        services.session_flag_implausible(session=session, reasons=exc.reasons)
        return api_error(
            422,
            "implausible",
            "these moves cannot have been watched on their schedule; the study team will "
            "review the session",
        )
    return _ok({"status": session.status, "completion": selectors.completion_target(session)})
