"""Public pages: the landing page and the JSON health report."""

from __future__ import annotations

from django.http import JsonResponse
from django.shortcuts import render
from django.views.decorators.cache import never_cache
from django.views.decorators.http import require_GET

from core.clients import client_address
from core.health import platform_health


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
        from studies import ratelimit

        verdict = ratelimit.hit("health", client_address(request))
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
