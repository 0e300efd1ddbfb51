"""Public pages: the landing page, the JSON health report, and the staff login's lockout."""

from __future__ import annotations

import math

from django.conf import settings
from django.http import JsonResponse
from django.shortcuts import render
from django.views.decorators.cache import never_cache
from django.views.decorators.http import require_GET

from core import ratelimit
from core.health import platform_health
from core.ratelimit import caller_address


@require_GET
def landing(request):
    return render(request, "core/landing.html")


@never_cache
@require_GET
def healthz(request):
    """``/healthz``: 200 when every part is up, 503 otherwise; ``?roundtrip=0`` skips the job.

    Anonymous callers (load balancers, uptime probes) get ``{"status": ...}`` only, a few
    times a second per address (429 beyond); the report of every part (workers, queues,
    versions) is for staff. The job round trip is cached (``HEALTH_ROUNDTRIP_CACHE_S``), so
    no caller can queue a ping per request.
    """
    staff = request.user.is_authenticated and request.user.is_staff
    if not staff:
        limit, window = settings.STUDIES_RATE_LIMITS["health"]
        verdict = ratelimit.hit("health", caller_address(request), limit=limit, window=window)
        if not verdict.allowed:
            response = JsonResponse({"status": "rate_limited"}, status=429)
            response["Retry-After"] = str(verdict.retry_after)
            return response
    report = platform_health(roundtrip=request.GET.get("roundtrip", "1") != "0")
    status = 200 if report["status"] == "ok" else 503
    if not staff:
        return JsonResponse({"status": report["status"]}, status=status)
    report["runtime"]["server"] = "asgi" if hasattr(request, "scope") else "wsgi"
    return JsonResponse(report, status=status)


def staff_locked_out(request, original_response=None, credentials=None):
    """The answer to a staff login while its account name or address is locked (django-axes'
    ``AXES_LOCKOUT_CALLABLE``): 429, ``Retry-After`` and a page saying when to try again.

    Every failure, also during the lock, starts the cool-off again (axes'
    ``AXES_RESET_COOL_OFF_ON_FAILURE_DURING_LOCKOUT``), so the wait is the whole cool-off.
    """
    cool_off = settings.AXES_COOLOFF_TIME.total_seconds()
    minutes = max(1, math.ceil(cool_off / 60))
    response = render(
        request,
        "accounts/locked_out.html",
        {"minutes": minutes, "failure_limit": settings.AXES_FAILURE_LIMIT},
        status=429,
    )
    response["Retry-After"] = str(int(math.ceil(cool_off)))
    response["Cache-Control"] = "no-store"
    return response
