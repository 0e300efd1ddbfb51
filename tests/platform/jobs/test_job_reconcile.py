"""Lost jobs are found without anyone opening a page: every worker reconciles periodically,
one at a time (a lease in Redis), so a lost message is re-sent once, not once per worker."""

from __future__ import annotations

import threading
from datetime import timedelta

import pytest
from django.utils import timezone

from jobs import broker
from jobs.models import Job
from jobs.tasks import RECONCILER_THREAD, reconcile_jobs_at_start, reconcile_once, stop_reconciler

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def test_a_queued_job_whose_message_vanished_is_sent_again_once(redis_server):
    broker.release("jobs-reconcile")
    job = Job.objects.create(kind="diagnostic", settings={"steps": 1, "seconds_per_step": 0.0})
    Job.objects.filter(pk=job.pk).update(
        task_id="lost-with-the-broker", created_at=timezone.now() - timedelta(minutes=5)
    )
    assert reconcile_once() is True
    job.refresh_from_db()
    assert job.task_id and job.task_id != "lost-with-the-broker"  # sent again
    assert reconcile_once() is False  # another worker within the period does nothing
    broker.release("jobs-reconcile")


def test_a_started_worker_keeps_a_reconciler_thread(redis_server):
    broker.release("jobs-reconcile")
    try:
        reconcile_jobs_at_start()
        reconcile_jobs_at_start()  # a second signal starts no second thread
        names = [t.name for t in threading.enumerate()]
        assert names.count(RECONCILER_THREAD) == 1
    finally:
        stop_reconciler()
    assert RECONCILER_THREAD not in [t.name for t in threading.enumerate()]
    broker.release("jobs-reconcile")
