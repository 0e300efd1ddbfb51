"""A job running when the platform stops runs again at the next start, and one waiting in
the broker is not lost with the broker's memory.

Its own module so that, as when ``make run`` stops, no worker of a short threshold is alive
while the platform is down: the module of the other liveness tests keeps two for itself, and
their reconcilers would find the job first (as they should) and so hide what a starting
worker does. The session's worker reconciles too, but its threshold is far longer.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from datetime import timedelta

import pytest
from django.utils import timezone

from errp.processes import ManagedProcess
from jobs.models import Job
from tests.platform.jobs.liveness import (
    STALE_S,
    queued_job,
    worker_starter,
)
from tests.platform.jobs.waiting import wait_for

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]
NO_WORKER = "errp-no-worker"
"""A queue no worker consumes: a job queued again here stays queued (the session's workers
would otherwise take it and run it while the test reads it)."""

QUEUE = "errp-restart"
"""Only this module's workers consume it."""


@pytest.fixture(autouse=True)
def _short_threshold(settings):
    settings.JOBS_STALE_AFTER_S = STALE_S


@pytest.fixture
def start_worker(process_env) -> Iterator[Callable[[str], ManagedProcess]]:
    """Start workers of :data:`QUEUE`; each is stopped at the end."""
    yield from worker_starter(process_env, QUEUE)


def test_a_job_running_when_the_platform_stops_succeeds_after_the_next_start(
    start_worker, redis_server
):
    import redis

    first = start_worker("liveR1")
    running = queued_job({"steps": 60, "seconds_per_step": 0.1}, queue=QUEUE)
    wait_for(running, lambda j: j.status == "running" and j.progress > 0.02)
    waiting = queued_job({"steps": 2, "seconds_per_step": 0}, queue=QUEUE)  # in the broker
    first.stop(grace=0.5)  # the platform stops (its worker is ended, as make run does)
    # ... and its private Redis keeps nothing across the restart.
    client = redis.Redis.from_url(redis_server)
    client.delete(QUEUE)
    ours = {running.task_id, waiting.task_id}
    for tag, raw in client.hgetall("unacked").items():
        if json.loads(raw)[0].get("headers", {}).get("id") in ours:
            client.hdel("unacked", tag)
    Job.objects.filter(pk=waiting.pk).update(created_at=timezone.now() - timedelta(minutes=1))
    running.refresh_from_db()
    assert running.status == "running"  # nothing knows it stopped yet
    start_worker("liveR2")  # the next start, at once; nobody reconciles but the worker
    running = wait_for(running, lambda j: j.finished, timeout=60)
    assert running.status == "succeeded", running.error
    assert running.attempts == 2 and running.result["steps"] == 60
    # Found by the starting worker's recovery or, if its beat was not yet old enough then,
    # by that worker's reconciler a moment later (which comes first is timing): either way
    # attempt 1 is given up and the job runs again on the new worker.
    assert "attempt 1 given up, queued again" in running.history
    assert "attempt 2 started" in running.history
    waiting = wait_for(waiting, lambda j: j.finished, timeout=30)
    assert waiting.status == "succeeded" and waiting.attempts == 1


def test_a_starting_worker_queues_again_what_ran_when_the_platform_stopped(
    monkeypatch, redis_server
):
    """What each worker does as it starts (:func:`jobs.services.job_recover_interrupted`):
    a job running with no beat for a few beat periods, its task on no answering worker, is
    a new attempt, and its history says why."""
    from jobs import broker
    from jobs.services import job_recover_interrupted

    monkeypatch.setattr(broker, "active_task_ids", lambda *a, **k: set())
    quiet_since = timezone.now() - timedelta(minutes=2)
    job = Job.objects.create(
        kind="diagnostic", status="running", settings={"steps": 1}, queue=NO_WORKER, task_id="gone",
        worker="elsewhere:1", heartbeat_at=quiet_since, started_at=quiet_since, attempts=1,
    )  # fmt: skip
    beating = Job.objects.create(
        kind="diagnostic", status="running", settings={"steps": 1}, queue=NO_WORKER, task_id="alive",
        worker="elsewhere:2", heartbeat_at=timezone.now(), started_at=quiet_since, attempts=1,
    )  # fmt: skip
    assert job_recover_interrupted() == 1
    job.refresh_from_db()
    beating.refresh_from_db()
    assert job.status == "queued" and "the platform stopped while it ran" in job.history
    assert beating.status == "running" and beating.history == ""
