"""The reaper never waits on a job row another session holds (on PostgreSQL a worker frozen
inside a transaction holds its job's row for ever), and PostgreSQL ends a session that sits
in a transaction longer than the threshold, so the frozen worker's locks go with it."""

from __future__ import annotations

import threading
import time
from datetime import timedelta

import pytest
from django.db import connection, connections, transaction
from django.utils import timezone

from jobs.models import Job
from jobs.services import job_reap_stale

pytestmark = pytest.mark.django_db(transaction=True)
NO_WORKER = "errp-no-worker"
"""A queue no worker consumes: a job queued again here stays queued (the session's workers
would otherwise take it and run it while the test reads it)."""
postgresql_only = pytest.mark.skipif(
    "connection.vendor != 'postgresql'", reason="SQLite locks the database, not rows"
)


def _stale_running_job() -> Job:
    long_ago = timezone.now() - timedelta(hours=1)
    return Job.objects.create(
        kind="diagnostic", status="running", settings={"steps": 1}, queue=NO_WORKER, task_id="gone-task",
        worker="elsewhere:1", heartbeat_at=long_ago, started_at=long_ago, attempts=1,
    )  # fmt: skip


@postgresql_only
def test_a_job_row_held_by_another_session_is_left_for_the_next_round(monkeypatch, redis_server):
    from jobs import broker

    monkeypatch.setattr(broker, "active_task_ids", lambda *a, **k: set())  # no worker runs it
    job = _stale_running_job()
    holding, release = threading.Event(), threading.Event()

    def hold_the_row():  # as a worker frozen in the middle of its progress write
        try:
            with transaction.atomic():
                Job.objects.select_for_update().get(pk=job.pk)
                holding.set()
                release.wait(30)
        finally:
            connections.close_all()

    holder = threading.Thread(target=hold_the_row)
    holder.start()
    try:
        assert holding.wait(10)
        started = time.monotonic()
        assert job_reap_stale() == 0  # not waited on ...
        assert time.monotonic() - started < 5
        job.refresh_from_db()
        assert job.status == "running" and job.lost_at is None
    finally:
        release.set()
        holder.join(10)
    assert job_reap_stale() == 1  # ... and reaped once the row is free
    job.refresh_from_db()
    assert job.status == "queued" and job.lost_at is not None


@postgresql_only
def test_postgresql_ends_a_session_idle_in_a_transaction_after_the_threshold(settings):
    from django.conf import settings as live

    options = live.DATABASES["default"]["OPTIONS"]["options"]
    wanted = max(1000, int(live.JOBS_STALE_AFTER_S * 1000))
    assert f"idle_in_transaction_session_timeout={wanted}" in options
    with connection.cursor() as cursor:
        cursor.execute("SHOW idle_in_transaction_session_timeout")
        shown = cursor.fetchone()[0]
    assert shown in (f"{wanted}ms", f"{wanted // 1000}s", f"{wanted // 60000}min")
