from django.apps import AppConfig


class JobsConfig(AppConfig):
    """Celery tasks and job records (decoder, zero-shot, RL); thin adapters over the science."""

    name = "jobs"
