"""Celery tasks. Each is a thin adapter: it takes ids or plain JSON values and calls services.

All tasks are JSON-serialised, acknowledged late (settings) and idempotent: ``run_job`` reads
everything from the job row and does nothing for a job that is already finished.
"""

from __future__ import annotations

import logging
import os
import platform
import socket
import sys
import traceback

from celery import shared_task
from celery.exceptions import SoftTimeLimitExceeded
from celery.signals import worker_ready
from django.db import InterfaceError, OperationalError
from kombu.exceptions import OperationalError as BrokerOperationalError

logger = logging.getLogger(__name__)

# Errors worth a retry: the database or broker blinked. Anything else is the job's own failure.
TRANSIENT_ERRORS = (OperationalError, InterfaceError, BrokerOperationalError, ConnectionError)


def runtime_info() -> dict:
    """Where this code runs: host, Python, and proof that stdlib ``platform`` is the real one."""
    return {
        "hostname": socket.gethostname(),
        "python": sys.version.split()[0],
        "platform_system": platform.system(),
        "platform_module": getattr(platform, "__file__", None),
    }


@worker_ready.connect
def reconcile_jobs_at_start(**_kwargs) -> None:
    """A worker that starts (e.g. after a broker restart) fails jobs whose worker vanished
    and re-sends tasks that the broker lost."""
    from jobs.services import job_reap_stale, job_requeue_lost

    try:
        job_reap_stale()
        job_requeue_lost()
    except Exception:  # noqa: BLE001 - never keep a worker from starting
        logger.exception("could not reconcile jobs at worker start")


@shared_task(name="jobs.tasks.ping", ignore_result=False, time_limit=30)
def ping(nonce: str, reply_to: str | None = None) -> dict:
    """The trivial round-trip job: echoes ``nonce`` with the worker's runtime facts.

    Idempotent; ``/healthz`` uses it to prove that the web process, Redis and a worker talk to
    each other. With ``reply_to`` the answer is also pushed to that Redis list (expiring in a
    minute), which the health check reads on a fresh connection: unlike the result backend's
    long-lived subscription, that survives a Redis restart.
    """
    answer = {"nonce": nonce, **runtime_info()}
    if reply_to:
        import json

        import redis
        from django.conf import settings

        client = redis.Redis.from_url(settings.REDIS_URL, socket_timeout=5)
        client.rpush(reply_to, json.dumps(answer))
        client.expire(reply_to, 60)
    return answer


@shared_task(
    bind=True,
    name="jobs.tasks.run_job",
    acks_late=True,
    reject_on_worker_lost=True,
    autoretry_for=TRANSIENT_ERRORS,
    retry_backoff=2,
    retry_backoff_max=60,
    max_retries=5,
    soft_time_limit=6 * 3600,
    time_limit=6 * 3600 + 60,
    ignore_result=True,
)
def run_job(self, job_id: int) -> None:
    """Run the job ``job_id`` with the runner of its kind and store the outcome."""
    from jobs.runners import RUNNERS, Progress
    from jobs.services import (
        JobCancelled,
        job_artifact_dir,
        job_claim,
        job_fail,
        job_mark_cancelled,
        job_succeed,
    )

    worker = f"{socket.gethostname()}:{os.getpid()}"
    job = job_claim(job_id=job_id, task_id=self.request.id or "", worker=worker)
    if job is None:
        return
    from jobs.services import FAN_OUT_KINDS

    if job.kind in FAN_OUT_KINDS:
        from jobs.services import job_fan_out

        job_fan_out(job=job)  # the children do the work; the last one to finish gathers
        return
    runner = RUNNERS[job.kind]
    artifact_dir = job_artifact_dir(job=job)
    try:
        result = runner.run(job.settings, Progress(job.pk, artifact_dir=artifact_dir))
    except JobCancelled:
        job_mark_cancelled(job_id=job.pk)
    except SoftTimeLimitExceeded:
        job_fail(job_id=job.pk, error="stopped: the job ran past its time limit")
    except TRANSIENT_ERRORS:
        raise  # Celery retries; the claim on the next try counts the attempt
    except Exception as error:  # noqa: BLE001 - the job failed: record why, do not retry
        logger.exception("job %s failed", job.pk)
        job_fail(
            job_id=job.pk,
            error=f"{type(error).__name__}: {error}\n\n{traceback.format_exc(limit=8)}",
        )
    else:
        job_succeed(job_id=job.pk, result=result, artifact_dir=artifact_dir)


@shared_task(
    name="jobs.tasks.gather_job",
    acks_late=True,
    reject_on_worker_lost=True,
    autoretry_for=TRANSIENT_ERRORS,
    retry_backoff=2,
    max_retries=5,
    ignore_result=True,
    soft_time_limit=1200,
    time_limit=1260,
)
def gather_job(parent_id: int) -> None:
    """Finish a fanned-out job (an RL experiment) from its children's results."""
    from jobs.services import job_fail, job_gather

    try:
        job_gather(parent_id=parent_id)
    except TRANSIENT_ERRORS:
        raise
    except Exception as error:  # noqa: BLE001 - record why the gather failed
        logger.exception("gathering job %s failed", parent_id)
        job_fail(
            job_id=parent_id, error=f"gathering the parts failed: {type(error).__name__}: {error}"
        )
