"""ASGI entry point: HTTP through Django, WebSockets through Channels (served by Daphne).

Every HTTP request passes ``core.body_limits`` first: a body larger than the anonymous limit
is read only once its credential has been checked against the database; anonymous
WebSockets are bounded per address and per process (``core.ws_limits``).

The participant API (``/study/<slug>/api/``) has a handler of its own without the site's
middleware chain (``config.participant_asgi``: the crowd's hot path).
"""

import os

from django.core.asgi import get_asgi_application

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")

# Django must be set up before anything imports models (consumers do).
django_asgi_app = get_asgi_application()

from channels.auth import AuthMiddlewareStack  # noqa: E402
from channels.routing import ProtocolTypeRouter, URLRouter  # noqa: E402
from channels.security.websocket import AllowedHostsOriginValidator  # noqa: E402
from django.conf import settings  # noqa: E402

from config.participant_asgi import PARTICIPANT_API, route_participant_api  # noqa: E402
from config.routing import websocket_urlpatterns  # noqa: E402
from core.body_limits import BodyLimitMiddleware  # noqa: E402
from core.ws_limits import AnonymousWebSocketLimit  # noqa: E402

application = ProtocolTypeRouter(
    {
        "http": BodyLimitMiddleware(
            route_participant_api(django_asgi_app),
            # A records batch may be larger than a form; its token is the handler's to check.
            open_paths=[(PARTICIPANT_API, settings.STUDIES_MAX_BATCH_BYTES)],
        ),
        "websocket": AllowedHostsOriginValidator(
            AuthMiddlewareStack(AnonymousWebSocketLimit(URLRouter(websocket_urlpatterns)))
        ),
    }
)
