"""Staff pages. Every view here needs a staff account."""

from __future__ import annotations

from django.contrib.admin.views.decorators import staff_member_required
from django.shortcuts import render

from core.health import platform_health


@staff_member_required(login_url="login")
def index(request):
    return render(request, "dashboards/index.html", {"health": platform_health(roundtrip=False)})
