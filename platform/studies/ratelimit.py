"""Fixed-window rate limits on the participant API, counted in Redis (shared by all web
processes).

Limits come from ``settings.STUDIES_RATE_LIMITS`` as ``(requests, seconds)`` per scope. When
Redis cannot be reached the request is let through (and a warning logged): a participant in
the middle of a study must not lose their session to an outage of the limiter.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import redis
from django.conf import settings

logger = logging.getLogger(__name__)
PREFIX = "errp:studies:rl:"
_clients: dict[str, redis.Redis] = {}


def _client() -> redis.Redis:
    url = settings.REDIS_URL
    if url not in _clients:
        _clients[url] = redis.Redis.from_url(
            url, socket_timeout=0.5, socket_connect_timeout=0.5, health_check_interval=30
        )
    return _clients[url]


@dataclass(frozen=True)
class Verdict:
    allowed: bool
    retry_after: int = 0
    count: int = 0
    limit: int = 0


def hit(scope: str, ident: str) -> Verdict:
    """Count one request of ``ident`` (a token hash, a client address) in ``scope``."""
    limit, window = settings.STUDIES_RATE_LIMITS[scope]
    now = time.time()
    bucket = int(now // window)
    key = f"{PREFIX}{scope}:{ident}:{bucket}"
    try:
        pipe = _client().pipeline()
        pipe.incr(key)
        pipe.expire(key, window + 1)
        count = int(pipe.execute()[0])
    except redis.RedisError as error:
        logger.warning("rate limiter unavailable (%s); letting the request through", error)
        return Verdict(True)
    if count > limit:
        return Verdict(
            False,
            retry_after=max(1, int((bucket + 1) * window - now) + 1),
            count=count,
            limit=limit,
        )
    return Verdict(True, count=count, limit=limit)


def reset() -> int:
    """Forget every counter (tests); returns how many were removed."""
    client = _client()
    keys = list(client.scan_iter(f"{PREFIX}*"))
    return client.delete(*keys) if keys else 0
