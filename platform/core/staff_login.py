"""The staff login's guard against password guessing: django-axes, configured for this site.

``settings.AXES_*`` (see ``config/settings.py``) lock an account name, and separately an
address, after ``AXES_FAILURE_LIMIT`` wrong passwords for ``AXES_COOLOFF_TIME``; a right
password resets the count, a locked one is refused without its password being checked (no
password hash is computed for it), and the answer is a 429 page saying when to retry
(:func:`core.views.staff_locked_out`). Addresses are the project's own
(:func:`core.ratelimit.caller_address`): ``X-Forwarded-For`` counts only behind a trusted
proxy and an IPv6 client is counted by its /64, so a guesser cannot pick a new address per
try.
"""

from __future__ import annotations

import ipaddress
import unicodedata

from axes.backends import AxesStandaloneBackend
from django.conf import settings

from core.ratelimit import caller_address

MAX_USERNAME = 150
"""Django's user name length: longer text is cut before it is counted (and stored)."""


def throttled_username(request, credentials: dict | None = None) -> str:
    """The account name failures are counted under: the typed name, NFKC-normalised,
    case-folded and stripped, so ``Admin``, ``ADMIN``, ``admin `` and a full-width ``ａｄｍｉｎ``
    share one count (an attacker gains nothing from spelling variants).

    Parameters
    ----------
    request : django.http.HttpRequest or None
    credentials : dict or None
        What ``authenticate`` was called with, when it was.
    """
    field = settings.AXES_USERNAME_FORM_FIELD
    value = (credentials or {}).get(field)
    if value is None and request is not None:
        value = getattr(request, "POST", {}).get(field)
    text = unicodedata.normalize("NFKC", str(value or "")).casefold().strip()
    return text[:MAX_USERNAME]


def throttled_address(request) -> str | None:
    """The client address failures are counted under (:func:`core.ratelimit.caller_address`:
    through trusted proxies only, an IPv6 client by its /64), or None for a request that has
    none (the test client's ``login()``, a shell): axes stores it in an IP address column,
    which PostgreSQL checks."""
    address = caller_address(request)
    try:
        return str(ipaddress.ip_address(address))
    except ValueError:
        return None


class StaffLoginThrottle(AxesStandaloneBackend):
    """Axes' check before the password backend, for logins that come with a request.

    ``authenticate`` without a request is no login over the web (``manage.py`` commands,
    the test client's ``login()``): there is no address to count and nothing to throttle, so
    it passes on to the next backend instead of failing as axes' own backend does.
    """

    def authenticate(self, request, username=None, password=None, **kwargs):
        if request is None:
            return None
        return super().authenticate(request, username=username, password=password, **kwargs)
