"""Jobs run on a real Celery worker: progress, results, failures, cancellation, a lost worker."""

import os
import signal
import time

import pytest

from jobs.models import Job
from jobs.services import job_cancel, job_create

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def _wait(job: Job, predicate, timeout: float = 120.0) -> Job:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job.refresh_from_db()
        if predicate(job):
            return job
        time.sleep(0.1)
    raise AssertionError(f"timed out; job is {job.status} {job.progress} {job.error!r}")


def test_a_job_runs_on_the_worker_and_stores_its_result(celery_worker):
    job = job_create(kind="diagnostic", settings={"steps": 5, "seconds_per_step": 0.05})
    job = _wait(job, lambda j: j.finished)
    assert job.status == "succeeded", job.error
    assert job.result["steps"] == 5 and job.progress == 1.0 and job.attempts == 1
    assert job.message == "done" and job.started_at <= job.finished_at


def test_a_failing_job_is_marked_failed_with_the_reason_and_not_retried(celery_worker):
    job = job_create(
        kind="diagnostic", settings={"steps": 3, "seconds_per_step": 0, "fail_at_step": 2}
    )
    job = _wait(job, lambda j: j.finished)
    assert job.status == "failed" and job.attempts == 1
    assert "RuntimeError: diagnostic job asked to fail at step 2" in job.error


def test_a_running_job_can_be_cancelled(celery_worker):
    job = job_create(kind="diagnostic", settings={"steps": 200, "seconds_per_step": 0.05})
    _wait(job, lambda j: j.status == "running" and j.progress > 0)
    job_cancel(job=job)
    job = _wait(job, lambda j: j.finished, timeout=20)
    assert job.status == "cancelled" and job.progress < 1.0


def test_a_worker_killed_mid_job_leaves_a_job_that_is_run_again(celery_worker):
    job = job_create(kind="diagnostic", settings={"steps": 30, "seconds_per_step": 0.05})
    job = _wait(job, lambda j: j.status == "running" and j.progress > 0.1)
    pid = int(job.worker.rsplit(":", 1)[1])
    os.kill(pid, signal.SIGKILL)  # the pool process running the task dies, as on OOM
    job = _wait(job, lambda j: j.finished, timeout=90)
    assert job.status == "succeeded", job.error
    assert job.attempts == 2 and job.result["steps"] == 30
    assert int(job.worker.rsplit(":", 1)[1]) != pid


def test_jobs_queued_when_redis_restarts_are_sent_again_and_run(celery_worker, redis_server):
    from datetime import timedelta

    import errp.testing
    from errp.processes import redis_process
    from jobs.services import job_requeue_lost

    busy = job_create(kind="diagnostic", settings={"steps": 40, "seconds_per_step": 0.05})
    _wait(busy, lambda j: j.status == "running")
    waiting = job_create(kind="diagnostic", settings={"steps": 2, "seconds_per_step": 0})
    # The only worker process is busy, so `waiting`'s message sits in Redis. Restart Redis
    # (no persistence, as make run starts it): the message is gone.
    port = errp.testing.TEST_REDIS_PORT
    restarted = redis_process(port, errp.testing.TEST_VAR_DIR / "redis-restarted")
    _stop_redis_on(port)
    restarted.start(timeout=20)
    try:
        _wait(busy, lambda j: j.finished)
        waiting.refresh_from_db()
        assert waiting.status == "queued"  # lost with the broker: nothing would ever run it
        assert job_requeue_lost(older_than=timedelta(0)) == 1
        waiting = _wait(waiting, lambda j: j.finished, timeout=120)
        assert waiting.status == "succeeded" and waiting.attempts == 1
    finally:
        errp.testing.RESTARTED_REDIS.append(restarted)


def _stop_redis_on(port: int) -> None:
    import redis

    redis.Redis(host="127.0.0.1", port=port).shutdown(nosave=True)


def test_a_queued_job_whose_message_is_still_in_redis_is_not_sent_twice(redis_server):
    from datetime import timedelta

    import redis
    from django.utils import timezone

    from jobs.services import job_enqueue, job_requeue_lost

    # A queue no worker consumes: the message waits there, as behind a long sweep.
    job = Job.objects.create(kind="diagnostic", settings={"steps": 1}, queue="errp-test-idle")
    job_enqueue(job=job)
    Job.objects.filter(pk=job.pk).update(created_at=timezone.now() - timedelta(minutes=5))
    client = redis.Redis.from_url(redis_server)
    try:
        assert client.llen("errp-test-idle") == 1
        assert job_requeue_lost() == 0 and client.llen("errp-test-idle") == 1
        client.delete("errp-test-idle")  # the message is lost (a broker restart)
        assert job_requeue_lost() == 1 and client.llen("errp-test-idle") == 1
        job.refresh_from_db()
        assert job.status == "queued" and job.task_id
    finally:
        client.delete("errp-test-idle")
