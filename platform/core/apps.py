from django.apps import AppConfig


class CoreConfig(AppConfig):
    """Landing page, health checks and the staff-login bootstrap."""

    name = "core"

    def ready(self) -> None:
        from core import checks  # noqa: F401 - registers the system checks
