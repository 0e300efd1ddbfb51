from django.apps import AppConfig


class JobsConfig(AppConfig):
    """Celery tasks and job records (decoder, zero-shot, RL); thin adapters over the science."""

    name = "jobs"

    def ready(self) -> None:
        from config.celery import app
        from jobs import broker, checks  # noqa: F401 - checks registers the system check

        broker.configure_celery(app)
