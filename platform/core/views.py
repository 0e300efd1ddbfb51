"""Public pages: the landing page and the JSON health report."""

from __future__ import annotations

from django.http import JsonResponse
from django.shortcuts import render
from django.views.decorators.cache import never_cache
from django.views.decorators.http import require_GET

from core.health import platform_health


@require_GET
def landing(request):
    return render(request, "core/landing.html")


@never_cache
@require_GET
def healthz(request):
    """``/healthz``: 200 when every part is up, 503 otherwise; ``?roundtrip=0`` skips the job."""
    report = platform_health(roundtrip=request.GET.get("roundtrip", "1") != "0")
    report["runtime"]["server"] = "asgi" if hasattr(request, "scope") else "wsgi"
    return JsonResponse(report, status=200 if report["status"] == "ok" else 503)
