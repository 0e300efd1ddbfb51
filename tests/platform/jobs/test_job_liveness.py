"""A job is judged by its worker's own beat, never by its progress: a silent job lives, a
frozen or killed worker is found out within about the threshold, a result that arrives after
a mistaken judgement is kept, and a cancelled job frees its slot at once (a job running when
the platform stops: ``test_job_restart``).

Real Celery workers (their own, on a queue of this module's, with a 3-second threshold) and
the session's Redis; this test process plays the reconciler (``job_reap_stale``).
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Iterator

import pytest

from errp.processes import ManagedProcess
from jobs.models import Job
from jobs.services import job_cancel
from tests.platform.jobs.liveness import (
    STALE_S,
    queued_job,
    start_worker_process,
    worker_starter,
)
from tests.platform.jobs.waiting import wait_for

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]

QUEUE = "errp-live"
"""Only this module's two shared workers consume it (the session's worker never takes these)."""
OWN_QUEUE = "errp-live-own"
"""The queue of the workers a test starts for itself (and kills)."""


@pytest.fixture(autouse=True)
def _short_threshold(settings):
    settings.JOBS_STALE_AFTER_S = STALE_S


def _start_worker(process_env, name: str, queue: str = QUEUE) -> ManagedProcess:
    return start_worker_process(process_env, name, queue)


@pytest.fixture
def start_worker(process_env) -> Iterator[Callable[[str], ManagedProcess]]:
    """Start workers of :data:`OWN_QUEUE`; each is stopped at the end."""
    yield from worker_starter(process_env, OWN_QUEUE)


@pytest.fixture(scope="module")
def workers(process_env) -> Iterator[list[ManagedProcess]]:
    """Two workers of this module's queue, one slot each, kept for the module."""
    pair = [_start_worker(process_env, "liveA"), _start_worker(process_env, "liveB")]
    yield pair
    for process in pair:
        if process.alive():
            os.killpg(process.pid, signal.SIGCONT)
            process.stop(grace=5)


def _queued(settings: dict, *, max_attempts: int = 3, queue: str = QUEUE) -> Job:
    return queued_job(settings, queue=queue, max_attempts=max_attempts)


_wait = wait_for


def _freeze(pid: int, *, group: bool = True) -> None:
    """SIGSTOP ``pid`` (its whole process group by default) at a moment it holds no write.

    On SQLite every writer of the machine takes turns through one ``flock``: a process
    frozen in the middle of a write keeps the turn, and every other writer (this test's
    reaper too) waits until it is thawed. That is SQLite's nature, not what these tests are
    about, so the freeze happens while this process holds the turn (the frozen process can
    then at most be waiting for it). On PostgreSQL a write locks only its rows.
    """
    from django.db import transaction

    with transaction.atomic():  # BEGIN IMMEDIATE: this process has the writer turn
        (os.killpg if group else os.kill)(pid, signal.SIGSTOP)


def _worker_of(job: Job, processes: list[ManagedProcess]) -> ManagedProcess:
    """The worker (main process) whose pool process runs ``job``."""
    pid = int(job.worker.rsplit(":", 1)[1])
    with open(f"/proc/{pid}/stat") as stat:
        parent = int(stat.read().rsplit(")", 1)[1].split()[1])
    return next(p for p in processes if p.pid == parent)


def test_a_job_silent_for_three_times_the_threshold_succeeds_with_its_result(workers):
    job = _queued({"steps": 1, "seconds_per_step": 3 * STALE_S})  # no report for 9 s
    job = _wait(job, lambda j: j.status == "running")
    # The reconciler runs all along: a job that reports nothing is not a lost job.
    job = _wait(job, lambda j: j.finished, timeout=60, reap=True)
    assert job.status == "succeeded", job.error
    assert job.result["steps"] == 1 and job.attempts == 1
    assert job.lost_at is None and job.history == ""
    assert job.result["seconds"] >= 3 * STALE_S


def test_a_frozen_worker_is_found_out_and_its_job_runs_again_on_another(workers):
    job = _queued({"steps": 80, "seconds_per_step": 0.1})
    job = _wait(job, lambda j: j.status == "running" and j.progress > 0.05)
    frozen = _worker_of(job, workers)
    _freeze(frozen.pid)  # main process and pool: no beat, no answer
    stopped_at = time.monotonic()
    try:
        job = _wait(job, lambda j: j.lost_at is not None, timeout=30, reap=True)
        found_after = time.monotonic() - stopped_at
        # Within about the threshold: plus Celery's answer (1.5 s) and a loaded machine.
        assert found_after < STALE_S + 10
        assert "thought lost" in job.history and "attempt 1 given up, queued again" in job.history
        job = _wait(job, lambda j: j.finished, timeout=60)
        assert job.status == "succeeded" and job.attempts == 2, job.error
        assert _worker_of(job, workers) is not frozen
    finally:
        os.killpg(frozen.pid, signal.SIGCONT)
    # Thawed, the first attempt ends too, stopped at its next beat or with a result not kept.
    job = _wait(
        job,
        lambda j: (
            "attempt 1 stopped: the job had already succeeded" in j.history
            or "a result of attempt 1 arrived after the job had succeeded and is not kept"
            in j.history
        ),
        timeout=30,
    )
    assert job.status == "succeeded" and job.attempts == 2 and job.result["steps"] == 80


def test_a_result_arriving_after_a_mistaken_reap_is_kept(workers):
    # One attempt allowed: the reap fails the job "worker lost"; the worker was only frozen.
    job = _queued({"steps": 80, "seconds_per_step": 0.1}, max_attempts=1)
    job = _wait(job, lambda j: j.status == "running" and j.progress > 0.05)
    frozen = _worker_of(job, workers)
    _freeze(frozen.pid)
    try:
        job = _wait(job, lambda j: j.finished, timeout=30, reap=True)
        assert job.status == "failed" and "thought lost" in job.error
    finally:
        os.killpg(frozen.pid, signal.SIGCONT)
    job = _wait(job, lambda j: j.status == "succeeded", timeout=30)
    assert job.result["steps"] == 80 and job.error == "" and job.attempts == 1
    assert "worker was thought lost at " in job.history
    assert "result of attempt 1 arrived at " in job.history and "is kept" in job.history


def test_a_killed_worker_is_found_out_and_its_job_failed_with_the_reason(start_worker):
    killed = start_worker("liveK")
    job = _queued({"steps": 100, "seconds_per_step": 0.1}, max_attempts=1, queue=OWN_QUEUE)
    job = _wait(job, lambda j: j.status == "running" and j.progress > 0.02)
    os.killpg(killed.pid, signal.SIGKILL)  # the whole worker, as the OOM killer or a crash
    killed_at = time.monotonic()
    job = _wait(job, lambda j: j.finished, timeout=30, reap=True)
    assert time.monotonic() - killed_at < STALE_S + 10
    assert job.status == "failed"
    assert "thought lost (no beat since" in job.error and "gave up after 1 attempts" in job.error


def test_cancel_stops_a_silent_job_and_frees_its_slot_within_10_s(workers):
    # Both slots busy with jobs that check nothing for a minute; one more waits behind.
    busy, other = (_queued({"steps": 1, "seconds_per_step": 60}) for _ in range(2))
    for job in (busy, other):
        _wait(job, lambda j: j.status == "running")
    behind = _queued({"steps": 1, "seconds_per_step": 0})
    time.sleep(1)
    behind.refresh_from_db()
    assert behind.status == "queued"
    cancelled_at = time.monotonic()
    job_cancel(job=busy)
    busy.refresh_from_db()
    assert busy.status == "cancelled"
    behind = _wait(behind, lambda j: j.finished, timeout=10)
    assert behind.status == "succeeded" and time.monotonic() - cancelled_at < 10
    busy.refresh_from_db()
    assert busy.status == "cancelled" and busy.result is None
    job_cancel(job=other)
    assert _wait(other, lambda j: j.finished).status == "cancelled"


def test_a_frozen_pool_process_counts_as_gone_though_its_worker_answers(workers):
    job = _queued({"steps": 80, "seconds_per_step": 0.1})
    job = _wait(job, lambda j: j.status == "running" and j.progress > 0.05)
    pool_process = int(job.worker.rsplit(":", 1)[1])
    _freeze(pool_process, group=False)  # only the process running the job
    try:
        job = _wait(job, lambda j: j.lost_at is not None, timeout=30, reap=True)
        assert "attempt 1 given up, queued again" in job.history
    finally:
        os.kill(pool_process, signal.SIGCONT)
    # Whichever attempt ends first gives the result; the job ends succeeded, once.
    job = _wait(job, lambda j: j.finished, timeout=60)
    assert job.status == "succeeded" and job.result["steps"] == 80, job.error
