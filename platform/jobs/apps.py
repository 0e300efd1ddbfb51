from django.apps import AppConfig


class JobsConfig(AppConfig):
    """Celery tasks and job records (decoder, zero-shot, RL); thin adapters over the science."""

    name = "jobs"

    def ready(self) -> None:
        from jobs import checks  # noqa: F401 - registers the system check
