"""WebSocket consumers of the core app."""

from __future__ import annotations

import time

from channels.generic.websocket import AsyncJsonWebsocketConsumer


class ClockConsumer(AsyncJsonWebsocketConsumer):
    """``ws/clock/``: answers each message with the server's clock.

    A browser sends ``{"client_time": performance.timeOrigin + performance.now()}`` and gets it
    back with ``server_time`` (Unix seconds), so it can estimate its clock offset and the round
    trip (NTP style) before timing-sensitive work.
    """

    async def receive_json(self, content, **kwargs):
        await self.send_json(
            {"client_time": content.get("client_time"), "server_time": time.time()}
        )
