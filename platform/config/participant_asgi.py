"""The participant API's own Django handler: the hot path of a crowd study, without the
middleware chain the rest of the site needs.

Every participant sends a batch of records every few seconds (``/study/<slug>/api/...``).
Under ASGI, Django runs its middleware chain in the sync thread as soon as one member is
sync-only (WhiteNoise, and every ``MiddlewareMixin`` method is a thread hop in async mode):
the thread for the chain, back to the event loop to resolve the view, the thread again for
the view. The participant API uses none of that chain: no cookies, sessions, CSRF (bearer
tokens; ``studies.api``), users, messages, static files or HTML. So its requests go to a
handler with one async middleware, which does on the event loop what
``SecurityMiddleware`` does (the HTTPS redirect and security headers behind a TLS proxy) and
what ``CommonMiddleware`` checks first (the ``Host`` against ``ALLOWED_HOSTS``), and then
one hop to the view's thread. Everything else is Django's usual handler.
"""

from __future__ import annotations

import re

from asgiref.sync import markcoroutinefunction
from django.core.exceptions import DisallowedHost
from django.core.handlers.asgi import ASGIHandler
from django.core.handlers.exception import convert_exception_to_response
from django.http import JsonResponse
from django.middleware.security import SecurityMiddleware

PARTICIPANT_API = re.compile(r"^/study/[-a-zA-Z0-9_]+/api/")
"""Paths the participant handler serves (``studies.urls``: session, records, complete)."""


class ParticipantSecurity:
    """``SecurityMiddleware`` and the ``Host`` check, on the event loop (neither does I/O)."""

    sync_capable = False
    async_capable = True

    def __init__(self, get_response) -> None:
        self.get_response = get_response
        self.security = SecurityMiddleware(get_response)
        markcoroutinefunction(self)

    async def __call__(self, request):
        try:
            request.get_host()  # raises on a Host outside ALLOWED_HOSTS
        except DisallowedHost:
            return JsonResponse(
                {"error": "bad_host", "detail": "this host name is not served here"}, status=400
            )
        redirect = self.security.process_request(request)
        if redirect is not None:
            return redirect
        response = await self.get_response(request)
        return self.security.process_response(request, response)


class ParticipantAPIHandler(ASGIHandler):
    """Django's ASGI handler with :class:`ParticipantSecurity` as its only middleware."""

    def load_middleware(self, is_async: bool = False) -> None:
        self._view_middleware = []
        self._template_response_middleware = []
        self._exception_middleware = []
        inner = convert_exception_to_response(self._get_response_async)
        self._middleware_chain = convert_exception_to_response(ParticipantSecurity(inner))


def route_participant_api(django_app, participant_app=None):
    """An ASGI app sending participant API requests to ``participant_app`` (a
    :class:`ParticipantAPIHandler` by default) and everything else to ``django_app``."""
    participant_app = participant_app or ParticipantAPIHandler()

    async def app(scope, receive, send):
        if scope["type"] == "http" and PARTICIPANT_API.match(scope.get("path", "")):
            return await participant_app(scope, receive, send)
        return await django_app(scope, receive, send)

    return app
