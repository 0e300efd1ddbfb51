"""Per-caller rate limits, counted in Redis (shared by every web process and host), and the
middleware that applies them to the token APIs.

:func:`hit` counts one request of a caller (a token's hash, a client address) in a fixed
window and says whether it is within ``limit`` requests per ``window`` seconds; any app can
use it (``studies.ratelimit`` names its scopes in ``settings.STUDIES_RATE_LIMITS``). When
Redis cannot be reached the request is let through and a warning logged: a participant in
the middle of a study, or a rig uploading a session, must not fail because the limiter is
down.

:class:`TokenRateLimitMiddleware` bounds the rig API (``/api/recordings/...``) and the jobs
API (``/api/jobs/...``) per token (``Authorization`` header, counted by its SHA-256, so a
made-up token is counted as well as a real one) and per client address
(:func:`caller_address`: through trusted proxies only, an IPv6 client by its /64), before
any view or
database work: a caller past either limit gets a JSON 429 with ``Retry-After``.
"""

from __future__ import annotations

import hashlib
import ipaddress
import logging
import time
from dataclasses import dataclass

import redis
from django.conf import settings
from django.http import JsonResponse

from core.api_edge import too_many_requests
from core.clients import client_address

logger = logging.getLogger(__name__)
PREFIX = "errp:rl:"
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
    """Whether a request is within its limit; ``retry_after`` seconds until it is."""

    allowed: bool
    retry_after: int = 0
    count: int = 0
    limit: int = 0


def hit(scope: str, ident: str, *, limit: int, window: int) -> Verdict:
    """Count one request of ``ident`` in ``scope``: at most ``limit`` per ``window`` seconds.

    Parameters
    ----------
    scope : str
        What is limited (``"api-token"``, ``"entry"`` ...): each scope has its own counts.
    ident : str
        Who is counted: a token's hash, a client address. Never a secret in clear.
    limit, window : int
        Requests allowed per fixed window of this many seconds.

    Returns
    -------
    Verdict
        ``allowed`` False past the limit, with the seconds until the window ends.
    """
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
        retry = max(1, int((bucket + 1) * window - now) + 1)
        return Verdict(False, retry_after=retry, count=count, limit=limit)
    return Verdict(True, count=count, limit=limit)


def reset() -> int:
    """Forget every counter (tests); returns how many were removed."""
    client = _client()
    keys = list(client.scan_iter(f"{PREFIX}*"))
    return client.delete(*keys) if keys else 0


IPV6_PREFIX = 64
"""An IPv6 client is counted by its /64: one host usually holds a whole /64 and can pick a
new address in it for every request."""


def address_bucket(address: str) -> str:
    """What an address is counted as: itself for IPv4, its /64 network for IPv6 (written as
    the network's first address, still a valid IP), unchanged when it is not an IP."""
    try:
        ip = ipaddress.ip_address(address)
    except ValueError:
        return address
    if ip.version == 4:
        return str(ip)
    if ip.ipv4_mapped is not None:  # ::ffff:192.0.2.1 is the IPv4 client 192.0.2.1
        return str(ip.ipv4_mapped)
    return str(ipaddress.ip_network(f"{ip}/{IPV6_PREFIX}", strict=False).network_address)


def caller_address(request) -> str:
    """The client address the limits count (:func:`core.clients.client_address`, through
    trusted proxies only), bucketed by :func:`address_bucket`."""
    return address_bucket(client_address(request))


def parse_rate(value: str) -> tuple[int, int]:
    """``"N/SECONDS"`` (or ``"N"``: per minute) -> ``(N, SECONDS)``.

    Raises
    ------
    ValueError
        Naming the text when it is not two positive integers.
    """
    count, _, seconds = value.strip().partition("/")
    try:
        pair = int(count), int(seconds or 60)
    except ValueError:
        raise ValueError(f"a rate is 'REQUESTS/SECONDS', got {value!r}") from None
    if pair[0] < 1 or pair[1] < 1:
        raise ValueError(f"a rate needs at least 1 request per at least 1 s, got {value!r}")
    return pair


def limited_response(verdict: Verdict, detail: str) -> JsonResponse:
    """The JSON 429 every limited API answers (:func:`core.api_edge.too_many_requests`):
    ``retry_after`` in the body and the header."""
    return too_many_requests(verdict.retry_after, detail)


TOKEN_API_PREFIXES = ("/api/recordings/", "/api/jobs/")
"""Paths :class:`TokenRateLimitMiddleware` limits (the rig API and the jobs API)."""


def token_ident(header: str) -> str:
    """How a credential is counted: the first 32 hex digits of the SHA-256 of the credential
    itself, without its scheme and spaces, so ``Token t``, ``token  t`` and ``Bearer t`` are
    one caller (spelling the header anew earns no fresh budget)."""
    scheme, _, credential = header.strip().partition(" ")
    secret = credential.strip() or scheme
    return hashlib.sha256(secret.encode("utf-8", "surrogatepass")).hexdigest()[:32]


class TokenRateLimitMiddleware:
    """Bound each caller of the token APIs (see the module docstring)."""

    def __init__(self, get_response) -> None:
        self.get_response = get_response

    def __call__(self, request):
        if request.path.startswith(TOKEN_API_PREFIXES):
            refused = self.refuse(request)
            if refused is not None:
                return refused
        return self.get_response(request)

    @staticmethod
    def refuse(request) -> JsonResponse | None:
        """The 429 for a caller past its limit, else None (the request goes on). Both counts
        take every request, refused ones too: a flood under one token also counts against
        its address."""
        header = request.headers.get("Authorization", "")
        limit, window = settings.API_RATE_LIMITS["address"]
        by_address = hit("api-address", caller_address(request), limit=limit, window=window)
        by_token = None
        if header:
            limit, window = settings.API_RATE_LIMITS["token"]
            by_token = hit("api-token", token_ident(header), limit=limit, window=window)
        if by_token is not None and not by_token.allowed:
            return limited_response(by_token, "too many requests with this token; retry later")
        if not by_address.allowed:
            return limited_response(by_address, "too many requests from this address; retry later")
        return None
