from django.apps import AppConfig


class CoreConfig(AppConfig):
    """Landing page, health checks and the staff-login bootstrap."""

    name = "core"
