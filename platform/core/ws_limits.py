"""Anonymous WebSockets, bounded (ASGI middleware, inside Channels' auth middleware).

A WebSocket is held open for as long as its client likes, each one an application instance
in a web process. Staff connections (job progress) pass; anonymous ones (the clock) count
against ``WS_ANONYMOUS_PER_ADDRESS`` per client address and ``WS_ANONYMOUS_TOTAL`` per web
process, and past either the handshake is refused (HTTP 403, before anything is accepted).
The per-address bound is generous on purpose: a class of participants behind one lab's
address shares it. Behind a reverse proxy the address is the client's as ``core.clients``
reads it (``ERRP_TRUSTED_PROXIES``), not the proxy's.
"""

from __future__ import annotations

import logging
from collections import Counter
from types import SimpleNamespace

from django.conf import settings

logger = logging.getLogger(__name__)


def scope_address(scope) -> str:
    """The client's address as ``core.clients`` counts it (``X-Forwarded-For`` only from a
    trusted proxy): behind nginx every socket comes from nginx's address."""
    from core.clients import client_address

    headers = dict(scope.get("headers") or [])
    meta = {
        "REMOTE_ADDR": (scope.get("client") or ["unknown"])[0],
        "HTTP_X_FORWARDED_FOR": headers.get(b"x-forwarded-for", b"").decode("latin-1"),
    }
    return client_address(SimpleNamespace(META=meta))


class AnonymousWebSocketLimit:
    """Refuse an anonymous WebSocket past the per-address or the per-process bound."""

    def __init__(self, app) -> None:
        self.app = app
        self.per_address: Counter = Counter()
        self.total = 0

    async def __call__(self, scope, receive, send):
        if scope["type"] != "websocket":
            return await self.app(scope, receive, send)
        user = scope.get("user")
        if user is not None and user.is_authenticated:
            return await self.app(scope, receive, send)
        address = scope_address(scope)
        per_address = int(getattr(settings, "WS_ANONYMOUS_PER_ADDRESS", 64))
        total = int(getattr(settings, "WS_ANONYMOUS_TOTAL", 512))
        if self.per_address[address] >= per_address or self.total >= total:
            logger.info(
                "refused an anonymous WebSocket from %s (%d open from it, %d in all)",
                address, self.per_address[address], self.total,
            )  # fmt: skip
            message = await receive()
            if message["type"] == "websocket.connect":
                await send({"type": "websocket.close", "code": 1013})  # before accept: 403
            return None
        self.per_address[address] += 1
        self.total += 1
        try:
            return await self.app(scope, receive, send)
        finally:
            self.per_address[address] -= 1
            if self.per_address[address] <= 0:
                del self.per_address[address]
            self.total -= 1
