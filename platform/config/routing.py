"""WebSocket routes of every app, gathered in one list for the ASGI router."""

from django.urls import path

from core.consumers import ClockConsumer
from jobs.consumers import JobProgressConsumer

websocket_urlpatterns = [
    path("ws/clock/", ClockConsumer.as_asgi()),
    path("ws/jobs/<int:job_id>/", JobProgressConsumer.as_asgi()),
]
