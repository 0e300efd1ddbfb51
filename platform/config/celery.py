"""The Celery app of the platform: JSON only, late acks, Redis broker and results.

Start a worker with ``celery -A config worker`` from ``platform/`` (``make run`` does). Scale out
by starting more workers, on this or other machines, pointing at the same Redis and database.
"""

import os

from celery import Celery

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")

app = Celery("errp")
app.config_from_object("django.conf:settings", namespace="CELERY")
app.autodiscover_tasks()
