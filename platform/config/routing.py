"""WebSocket routes of every app, gathered in one list for the ASGI router."""

from django.urls import path

from core.consumers import ClockConsumer

websocket_urlpatterns = [
    path("ws/clock/", ClockConsumer.as_asgi()),
]
