"""Django project configuration of the ErrP Lab platform.

The Celery app is imported here so that ``@shared_task`` binds to it whenever Django starts
(web process, management commands, workers).
"""

from config.celery import app as celery_app

__all__ = ("celery_app",)
