"""Live job progress over WebSockets (Channels, Redis layer)."""

from __future__ import annotations

from channels.db import database_sync_to_async
from channels.generic.websocket import AsyncJsonWebsocketConsumer


class JobProgressConsumer(AsyncJsonWebsocketConsumer):
    """``ws/jobs/<id>/``: the job's state on connect, then every change. Staff only."""

    async def connect(self):
        user = self.scope.get("user")
        if not (user and user.is_authenticated and user.is_staff):
            await self.close(code=4403)
            return
        self.job_id = int(self.scope["url_route"]["kwargs"]["job_id"])
        event = await self._current()
        if event is None:
            await self.close(code=4404)
            return
        self.group = f"job-{self.job_id}"
        await self.channel_layer.group_add(self.group, self.channel_name)
        await self.accept()
        await self.send_json(event)

    async def disconnect(self, code):
        if hasattr(self, "group"):
            await self.channel_layer.group_discard(self.group, self.channel_name)

    async def job_update(self, message):
        await self.send_json(message["job"])

    @database_sync_to_async
    def _current(self):
        from jobs.selectors import job_get
        from jobs.services import job_event

        job = job_get(job_id=self.job_id)
        return job_event(job) if job else None
