"""Who is calling: the client's address as the rate limits count it, behind trusted proxies.

Behind nginx (or any reverse proxy) every request comes from the proxy's address, so a
limit per ``REMOTE_ADDR`` would put all participants in one bucket. With
``ERRP_TRUSTED_PROXIES`` (comma-separated addresses or networks, e.g.
``127.0.0.1,10.0.0.0/8``) a request from a trusted proxy is attributed to the address the
proxies appended to ``X-Forwarded-For``: the rightmost one that is not a trusted proxy
(addresses further left were written by the client and prove nothing). Without the setting,
``X-Forwarded-For`` is ignored: anyone can send it.
"""

from __future__ import annotations

import ipaddress
from functools import lru_cache

from django.conf import settings


@lru_cache(maxsize=8)
def _networks(spec: tuple[str, ...]):
    return tuple(ipaddress.ip_network(item, strict=False) for item in spec)


def _trusted(address: str) -> bool:
    try:
        ip = ipaddress.ip_address(address.strip())
    except ValueError:
        return False
    return any(ip in network for network in _networks(tuple(settings.TRUSTED_PROXIES)))


def client_address(request) -> str:
    """The address the request came from, through trusted proxies (see the module)."""
    remote = request.META.get("REMOTE_ADDR", "") or "unknown"
    if not settings.TRUSTED_PROXIES or not _trusted(remote):
        return remote
    forwarded = [a.strip() for a in request.META.get("HTTP_X_FORWARDED_FOR", "").split(",")]
    for address in reversed([a for a in forwarded if a]):
        if not _trusted(address):
            try:
                return str(ipaddress.ip_address(address))
            except ValueError:
                return remote  # a malformed hop: count the proxy, not a made-up name
    return remote
