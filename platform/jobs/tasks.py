"""Celery tasks. Each is a thin adapter: it takes ids or plain JSON values and calls services.

All tasks are JSON-serialised, acknowledged late (settings) and idempotent: ``run_job`` reads
everything from the job row and does nothing for a job that is already finished. What a job
does is its kind's (:mod:`jobs.kinds`); the task hands the kind a :class:`Progress` and a
fresh artifact folder, and the services store what comes back.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import os
import platform
import re
import socket
import sys
import threading
import time
import traceback

from celery import shared_task
from celery.exceptions import SoftTimeLimitExceeded
from celery.signals import worker_ready
from django.db import InterfaceError, OperationalError
from kombu.exceptions import OperationalError as BrokerOperationalError

logger = logging.getLogger(__name__)

# Errors worth a retry: the database or broker blinked. Anything else is the job's own failure.
TRANSIENT_ERRORS = (OperationalError, InterfaceError, BrokerOperationalError, ConnectionError)


class Progress:
    """The progress callable a running kind gets: stores progress through
    :func:`jobs.services.job_report_progress`, at most one write per ``every`` seconds (and
    every log line), with an estimate of the time left from the rate measured in the current
    phase over its last :attr:`window` seconds (a job's phases run at different rates: the
    current phase's rate is the one that says how long the rest takes), none before a little
    of the phase is measured.

    A report the throttle holds back is never lost: it is written before the first report
    of the next phase, by the worker's beat (:class:`WorkerBeat`) within a beat period, and
    by :meth:`flush` at the end. A phase is what a message says before its first digit
    ("fold 3/10" and "fold 4/10" are one phase, "loaded recording 15/15" another).

    Calling it raises :class:`jobs.services.JobCancelled` when staff cancelled the job or
    another attempt finished it (the beat finds out; no query per call), so a kind that
    reports at every fold, episode or part is stopped there.
    """

    window = 60.0

    def __init__(self, job_id: int, *, every: float = 0.5, attempt: int | None = None) -> None:
        self.job_id = job_id
        self.every = every
        self.attempt = attempt
        self.started = time.monotonic()
        self.stop_reason: str | None = None
        """Set (by the beat) when the job must stop: the next call raises."""
        self._last = 0.0
        self._phase: str | None = None
        self._phase_started = self.started
        self._seen: collections.deque = collections.deque()  # (monotonic s, fraction)
        self._pending: tuple[float, str, float | None] | None = None
        self._lock = threading.Lock()

    @staticmethod
    def phase_of(message: str) -> str:
        """The phase a message reports on: its text before the first digit."""
        return re.split(r"\d", message, maxsplit=1)[0].strip()

    def eta(self, now: float, fraction: float, phase: str = "") -> float | None:
        """Seconds left at the rate of the current ``phase`` (None: not measured yet)."""
        from jobs.services import eta_from

        if phase != self._phase:
            self._phase, self._phase_started = phase, now
            self._seen.clear()
        self._seen.append((now, fraction))
        while len(self._seen) > 2 and now - self._seen[0][0] > self.window:
            self._seen.popleft()
        then, earlier = self._seen[0]
        if eta_from(fraction, now - self.started) is None:  # too little measured yet
            return None
        if now - then < 3.0 or fraction <= earlier:
            return None  # this phase has not shown its rate yet: no guess from another's
        return (1.0 - fraction) * (now - then) / (fraction - earlier)

    def check(self) -> None:
        """Raise :class:`jobs.services.JobCancelled` if the job must stop."""
        if self.stop_reason is not None:
            from jobs.services import JobCancelled

            raise JobCancelled(self.stop_reason)

    def stop(self, reason: str) -> None:
        """Make the next call (or :meth:`check`) raise: the job must stop."""
        self.stop_reason = reason

    def __call__(self, fraction: float, message: str = "", log: str = "") -> None:
        self.check()
        now = time.monotonic()
        phase = self.phase_of(message)
        with self._lock:
            eta = self.eta(now, fraction, phase)
            pending, self._pending = self._pending, None
            if pending is not None and self.phase_of(pending[1]) != phase:
                self._write(*pending)  # the last report of the phase that ended
            elif not log and fraction < 1.0 and now - self._last < self.every:
                self._pending = (fraction, message, eta)
                return
            self._last = now
            self._write(fraction, message, eta, log)

    def flush(self) -> None:
        """Write the report the throttle held back, if any (the beat, the end of a run)."""
        with self._lock:
            pending, self._pending = self._pending, None
            if pending is not None:
                self._last = time.monotonic()
                self._write(*pending)

    def _write(self, fraction: float, message: str, eta, log: str = "") -> None:
        from jobs.services import JobCancelled, job_report_progress

        try:
            job_report_progress(
                job_id=self.job_id, fraction=fraction, message=message, log=log,
                eta_seconds=eta, attempt=self.attempt,
            )  # fmt: skip
        except JobCancelled as cancelled:
            self.stop(str(cancelled))
            raise
        except (OperationalError, InterfaceError) as error:
            # A busy or blinking database must not restart a long job for a progress line;
            # the next report (or the result) is written when it answers again.
            logger.warning("job %s: progress not stored (%s)", self.job_id, error)


class WorkerBeat:
    """The worker process's own heartbeat for one running attempt: a thread that calls
    :func:`jobs.services.job_heartbeat` every ``every`` seconds, whatever the job's code is
    doing (a long fit, a silent CV), writes the progress report the throttle held back, and
    tells the job's :class:`Progress` to stop when the job was cancelled or finished by
    another attempt. A frozen (SIGSTOP) or killed process stops beating: that, and nothing
    the job reports, is what the reaper reads. Use as a context manager around the run.
    """

    def __init__(self, job_id: int, attempt: int, progress: Progress, every: float) -> None:
        self.job_id, self.attempt, self.progress, self.every = job_id, attempt, progress, every
        self._done = threading.Event()
        self._thread = threading.Thread(
            target=self._run, name=f"errp-job-beat-{job_id}", daemon=True
        )

    def __enter__(self) -> WorkerBeat:
        self._thread.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self._done.set()
        self._thread.join(timeout=10)

    def _run(self) -> None:
        from django.db import connections

        from jobs.services import Beat, JobCancelled, job_heartbeat

        try:
            while not self._done.wait(self.every):
                try:
                    beat = job_heartbeat(job_id=self.job_id, attempt=self.attempt)
                    if beat == Beat.STOP:
                        self.progress.stop(f"job {self.job_id} was cancelled or finished")
                        continue
                    self.progress.flush()
                except JobCancelled:
                    continue  # flush found it cancelled: Progress raises at its next call
                except Exception:  # noqa: BLE001 - a database blink: beat again next period
                    logger.warning("job %s: beat not stored", self.job_id, exc_info=True)
        finally:
            connections.close_all()  # this thread's connections only


def runtime_info() -> dict:
    """Where this code runs: host, Python, and proof that stdlib ``platform`` is the real one."""
    return {
        "hostname": socket.gethostname(),
        "python": sys.version.split()[0],
        "platform_system": platform.system(),
        "platform_module": getattr(platform, "__file__", None),
    }


def reconcile_once() -> bool:
    """Fail jobs whose worker vanished and re-send tasks the broker lost, unless another
    process did so within the last period (a lease in Redis: two workers never re-send the
    same job twice). True when this call did the work."""
    from django.conf import settings

    from jobs import broker
    from jobs.services import job_reap_stale, job_requeue_lost

    if not broker.lease("jobs-reconcile", settings.JOBS_RECONCILE_EVERY_S):
        return False
    job_reap_stale()
    job_requeue_lost()
    return True


def recover_at_start(stop: threading.Event | None = None) -> None:
    """What a starting worker does once: queue again the jobs that were running or queued
    when the platform stopped (their worker is gone and the private broker kept nothing).

    Runs on the reconciler thread, not in the ``worker_ready`` handler, so this worker's
    main process is free to answer Celery's "what are you running?" meanwhile.
    """
    from datetime import timedelta

    from jobs.services import beat_every, job_recover_interrupted, job_requeue_lost

    requeued = job_recover_interrupted()
    sent = job_requeue_lost(older_than=timedelta(seconds=10))
    # A quick restart finds the stopped job's last beat too recent to judge: look again once
    # three beat periods have passed since it (rather than a whole threshold later).
    if not (stop or threading.Event()).wait(3 * beat_every() + 1):
        requeued += job_recover_interrupted()
    if requeued or sent:
        logger.warning(
            "at start: %s interrupted job(s) queued again, %s lost message(s) sent again",
            requeued, sent,
        )  # fmt: skip


def _reconcile_forever(stop: threading.Event, every: float) -> None:
    from django.db import connections

    try:
        recover_at_start(stop)
    except Exception:  # noqa: BLE001 - a database or broker blink; the periods go on
        logger.warning("recovering interrupted jobs at start failed", exc_info=True)
    finally:
        connections.close_all()
    while not stop.wait(every):
        try:
            reconcile_once()
        except Exception:  # noqa: BLE001 - a database or broker blink; try next period
            logger.warning("periodic job reconciliation failed", exc_info=True)
        finally:
            connections.close_all()  # this thread's connections, not the pool processes'


RECONCILER_THREAD = "errp-job-reconciler"
_reconciler_stop = threading.Event()


def stop_reconciler(timeout: float = 5.0) -> None:
    """Stop this process's reconciler thread (tests; a worker's ends with its process)."""
    _reconciler_stop.set()
    for thread in threading.enumerate():
        if thread.name == RECONCILER_THREAD:
            thread.join(timeout)
    _reconciler_stop.clear()


@worker_ready.connect
def reconcile_jobs_at_start(**_kwargs) -> None:
    """A worker that starts (e.g. after a broker restart) fails jobs whose worker vanished
    and re-sends tasks that the broker lost, then keeps doing so every
    ``JOBS_RECONCILE_EVERY_S`` (a lost message is found without anyone opening /jobs/)."""
    from django.conf import settings

    try:
        reconcile_once()
    except Exception:  # noqa: BLE001 - never keep a worker from starting
        logger.exception("could not reconcile jobs at worker start")
    if not any(t.name == RECONCILER_THREAD for t in threading.enumerate()):
        threading.Thread(
            target=_reconcile_forever,
            args=(_reconciler_stop, settings.JOBS_RECONCILE_EVERY_S),
            name=RECONCILER_THREAD,
            daemon=True,
        ).start()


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
    """Run the job ``job_id`` as its kind says and store the outcome."""
    from jobs.kinds import Outcome, RunContext, get_kind
    from jobs.services import (
        JobCancelled,
        beat_every,
        job_artifact_dir,
        job_claim,
        job_fail,
        job_fan_out,
        job_mark_cancelled,
        job_succeed,
    )

    worker = f"{socket.gethostname()}:{os.getpid()}"
    job = job_claim(job_id=job_id, task_id=self.request.id or "", worker=worker)
    if job is None:
        return
    attempt = job.attempts
    kind = get_kind(job.kind)
    if kind.fans_out:
        try:
            job_fan_out(job=job)  # the parts do the work; the last one to finish gathers
        except TRANSIENT_ERRORS:
            raise
        except Exception as error:  # noqa: BLE001 - a plan that fails fails the job
            logger.exception("job %s could not be split into parts", job.pk)
            job_fail(
                job_id=job.pk, error=f"splitting into parts failed: {type(error).__name__}: {error}"
            )
        return
    artifact_dir = job_artifact_dir(job=job)
    progress = Progress(job.pk, attempt=attempt)
    context = RunContext(job_id=job.pk, progress=progress, artifact_dir=artifact_dir)
    try:
        with WorkerBeat(job.pk, attempt, progress, beat_every()):
            outcome = Outcome.of(kind.run(job.settings, context))
            with contextlib.suppress(JobCancelled):
                progress.flush()  # the last report of the last phase
    except JobCancelled:
        job_mark_cancelled(job_id=job.pk, attempt=attempt)  # another attempt's outcome stays
    except SoftTimeLimitExceeded:
        job_fail(job_id=job.pk, error="stopped: the job ran past its time limit", attempt=attempt)
    except TRANSIENT_ERRORS:
        raise  # Celery retries; the claim on the next try counts the attempt
    except Exception as error:  # noqa: BLE001 - the job failed: record why, do not retry
        logger.exception("job %s failed", job.pk)
        job_fail(
            job_id=job.pk,
            error=f"{type(error).__name__}: {error}\n\n{traceback.format_exc(limit=8)}",
            attempt=attempt,
        )
    else:
        try:
            job_succeed(
                job_id=job.pk,
                result=outcome.result,
                artifact_dir=artifact_dir,
                follow_ups=outcome.follow_ups,
                attempt=attempt,
            )
        except TRANSIENT_ERRORS:
            raise
        except Exception as error:  # noqa: BLE001 - never leave a job "running" for the reaper
            logger.exception("job %s: its result could not be stored", job.pk)
            job_fail(
                job_id=job.pk,
                error=f"the result could not be stored: {type(error).__name__}: {error}",
            )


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
    """Finish a fanned-out job from its parts' results (its kind's gather)."""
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
