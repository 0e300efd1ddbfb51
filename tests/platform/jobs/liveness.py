"""What the liveness tests share: real workers with a short threshold, and a diagnostic job
queued as the platform queues one (waiting for a state: :mod:`tests.platform.jobs.waiting`)."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterator

import errp.testing
from errp.processes import ManagedProcess, worker_process
from jobs.kinds import validate_settings
from jobs.models import Job
from jobs.services import job_enqueue

STALE_S = 3.0
"""The tests' threshold (``ERRP_JOB_STALE_AFTER``): a worker without a beat this long is lost."""


def start_worker_process(process_env: dict, name: str, queue: str) -> ManagedProcess:
    """A Celery worker of ``queue`` with the tests' threshold, started and answering."""
    env = {**process_env, "ERRP_JOB_STALE_AFTER": str(STALE_S)}
    run_dir = errp.testing.TEST_VAR_DIR / f"liveness-{name}"
    return worker_process(run_dir, env, name=name, queues=queue).start(timeout=90)


def worker_starter(process_env: dict, queue: str) -> Iterator[Callable[[str], ManagedProcess]]:
    """For a fixture: yields ``start(name)``, which starts a worker of ``queue``; every one
    started is thawed (a test may have frozen it) and stopped at the end."""
    started: list[ManagedProcess] = []

    def start(name: str) -> ManagedProcess:
        started.append(start_worker_process(process_env, name, queue))
        return started[-1]

    yield start
    for process in started:
        if process.alive():
            os.killpg(process.pid, signal.SIGCONT)
            process.stop(grace=5)


def queued_job(settings: dict, *, queue: str, max_attempts: int = 3) -> Job:
    """A diagnostic job with ``settings``, stored and sent to ``queue``."""
    clean = validate_settings("diagnostic", settings)
    job = Job.objects.create(
        kind="diagnostic", settings=clean, queue=queue, max_attempts=max_attempts
    )
    job_enqueue(job=job)
    return job
