"""Fixed-window rate limits of the participant side (core.ratelimit's counter in Redis).

Limits come from ``settings.STUDIES_RATE_LIMITS`` as ``(requests, seconds)`` per scope:
``api`` per session token, ``api_address`` per client address on the participant API,
``entry`` per client address on the pages that admit people (entry, consent, resume),
``start`` per address on the sessions those pages create (consents accepted),
``health`` per address on the anonymous ``/healthz``. When Redis cannot be reached the
request is let through (and a warning logged): a participant in the middle of a study must
not lose their session to an outage of the limiter.
"""

from __future__ import annotations

from django.conf import settings

from core import ratelimit as _core
from core.ratelimit import Verdict

__all__ = ["Verdict", "hit", "reset"]


def hit(scope: str, ident: str) -> Verdict:
    """Count one request of ``ident`` (a token hash, a client address) in ``scope``."""
    limit, window = settings.STUDIES_RATE_LIMITS[scope]
    return _core.hit(f"studies:{scope}", ident, limit=limit, window=window)


def reset() -> int:
    """Forget every counter, of every scope (tests); returns how many were removed."""
    return _core.reset()
