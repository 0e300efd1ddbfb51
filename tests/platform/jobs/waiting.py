"""Waiting for a job the way a test should: fresh from the database, until a state holds,
failing with where the job stands when it does not come."""

from __future__ import annotations

import time
from collections.abc import Callable

from jobs.models import Job


def wait_for(
    job: Job, predicate: Callable[[Job], bool], timeout: float = 60.0, reap: bool = False
) -> Job:
    """``job`` fresh from the database once ``predicate(job)`` holds (reaping on each look if
    ``reap``, as the reconciler would); fails the test after ``timeout`` seconds."""
    from jobs.services import job_reap_stale

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if reap:
            job_reap_stale()
        job.refresh_from_db()
        if predicate(job):
            return job
        time.sleep(0.2)
    raise AssertionError(
        f"timed out after {timeout} s; job is {job.status} at {job.progress}: "
        f"{job.message!r} {job.error!r}"
    )


def wait_finished(job: Job, timeout: float = 240.0) -> Job:
    """``job`` once it has finished (succeeded, failed or cancelled)."""
    return wait_for(job, lambda j: j.finished, timeout)
