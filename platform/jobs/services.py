"""Writes and actions of the jobs app (HackSoft style: keyword-only, one purpose each, atomic).

A job's life: :func:`job_create` (queued, its task sent after the transaction commits) ->
:func:`job_claim` by a worker (running, attempt n) -> :func:`job_heartbeat` from the worker
process every few seconds and :func:`job_report_progress` when the job's code reports ->
:func:`job_succeed` / :func:`job_fail` / cancelled. Every transition is guarded by the current
status and the attempt, so a task delivered twice (late acks, a worker lost mid-task) never
runs a finished job again, and a job never stays "running" forever (:func:`job_reap_stale`).

Liveness comes from the worker, not from progress: a job is judged lost only when its worker
has not beaten for :func:`stale_after` *and* Celery says its task runs on no worker. A result
is never thrown away: one that arrives after a mistaken judgement is kept (and the record says
so); when two attempts end up running, the first result to arrive wins and the other attempt
is stopped.
"""

from __future__ import annotations

import contextlib
import logging
import math
import mimetypes
import shutil
from collections.abc import Sequence
from datetime import timedelta
from pathlib import Path

from asgiref.sync import async_to_sync
from channels.layers import get_channel_layer
from django.conf import settings as django_settings
from django.db import transaction
from django.db.models import Avg, Count, Exists, OuterRef, Q
from django.utils import timezone

from core import media
from jobs import broker
from jobs.kinds import FinishedPart, FollowUp, GatherContext, get_kind, validate_settings
from jobs.models import ApiToken, Job, JobArtifact

logger = logging.getLogger(__name__)

LOG_TAIL_CHARS = 4000
HISTORY_CHARS = 4000


def stale_after() -> timedelta:
    """No beat from a running job's worker for this long: ask Celery whether it is gone
    (``ERRP_JOB_STALE_AFTER``, seconds, default 600)."""
    return timedelta(seconds=max(float(django_settings.JOBS_STALE_AFTER_S), 1.0))


def beat_every() -> float:
    """Seconds between two beats of a running job's worker: a quarter of the threshold (a
    few missed beats are no death), at most 5 s, at least 0.25 s."""
    return min(5.0, max(0.25, stale_after().total_seconds() / 4))


class JobCancelled(Exception):
    """Raised inside a running job when staff asked to cancel it."""


def job_create(*, kind: str, settings: dict, user=None, parent: Job | None = None) -> Job:
    """Record a job and queue its task once the surrounding transaction commits."""
    clean = validate_settings(kind, settings)  # an unknown kind is a SettingsError too
    with transaction.atomic():
        job = Job.objects.create(
            kind=kind,
            settings=clean,
            created_by=user if getattr(user, "is_authenticated", False) else None,
            parent=parent,
            queue=get_kind(kind).queue,
        )
        if parent is None:
            transaction.on_commit(lambda: job_enqueue(job=job))
    return job


def job_enqueue(*, job: Job) -> None:
    """Send the job's task; its id is stored first, so the row always names the message
    that may run it next (a stray older message is told apart by :func:`job_claim`)."""
    from celery.utils import uuid

    from jobs.tasks import run_job

    task_id = uuid()
    Job.objects.filter(pk=job.pk).exclude(status=Job.Status.RUNNING).update(task_id=task_id)
    job.task_id = task_id
    run_job.apply_async(args=[job.pk], queue=job.queue, task_id=task_id)


def _note(job: Job, line: str, now=None) -> None:
    """Append one line to the job's history (saved with the job by the caller)."""
    stamp = f"{(now or timezone.now()):%Y-%m-%d %H:%M:%S} UTC"
    job.history = (job.history + f"{stamp}: {line}\n")[-HISTORY_CHARS:]


def job_claim(*, job_id: int, task_id: str, worker: str = "") -> Job | None:
    """Mark the job running for this task as a new attempt; None when there is nothing to run.

    Nothing to run: the job is finished, cancelled before it started, or running in another
    attempt that is alive (a stray copy of an older message: another task id, and a beat
    within :func:`stale_after`). A job found "running" otherwise is a redelivery after its
    worker was lost: it is run again until ``max_attempts`` is reached, then marked failed
    with the reason. The returned job's ``attempts`` is this attempt's number.
    """
    with transaction.atomic():
        job = Job.objects.select_for_update().filter(pk=job_id).first()
        if job is None:
            logger.warning("job %s does not exist (deleted?); nothing to run", job_id)
            return None
        if job.finished:
            return None
        now = timezone.now()
        if job.cancel_requested:
            _finish(job, Job.Status.CANCELLED, error="cancelled before it started", now=now)
            return None
        if (
            job.status == Job.Status.RUNNING
            and task_id != job.task_id
            and job.heartbeat_at is not None
            and now - job.heartbeat_at < stale_after()
        ):
            logger.warning(
                "job %s: task %s is a stray copy; attempt %s (task %s) is alive",
                job.pk, task_id, job.attempts, job.task_id,
            )  # fmt: skip
            return None
        if job.attempts >= job.max_attempts:
            _finish(
                job,
                Job.Status.FAILED,
                error=f"gave up after {job.attempts} attempts: the worker running it was lost",
                now=now,
            )
            return None
        redelivered = job.status == Job.Status.RUNNING  # its worker died mid-task
        job.status = Job.Status.RUNNING
        job.attempts += 1
        job.task_id = task_id
        job.worker = worker[:200]
        job.started_at = job.started_at or now
        job.heartbeat_at = now
        fields = ["status", "attempts", "task_id", "worker", "started_at", "heartbeat_at"]
        if job.attempts > 1:  # run again from the start: say so, never show the old progress
            job.progress, job.eta_seconds = 0.0, None
            reason = (
                "its worker was lost" if redelivered or not job.lost_at else job_lost_reason(job)
            )
            job.message = f"started again (attempt {job.attempts}): {reason}"[:200]
            _note(job, f"attempt {job.attempts} started on {job.worker}", now)
            fields += ["progress", "eta_seconds", "message", "history"]
        job.save(update_fields=fields)
    _broadcast(job)
    return job


def job_lost_reason(job: Job) -> str:
    """Why the job's last attempt was given up (the last line of its history that says)."""
    for line in reversed(job.history.splitlines()):
        _, _, text = line.partition(" UTC: ")
        if text.startswith(("worker ", "the platform ")):
            return text
    return "its worker was lost"


class Beat:
    """What a beat tells the attempt that sent it."""

    ALIVE = "alive"
    """The job is this attempt's: go on."""
    ORPHANED = "orphaned"
    """The job was given up on this attempt (its worker judged lost) but is not over: go
    on, the result will be kept if it is the first to arrive."""
    STOP = "stop"
    """Cancelled, or finished by another attempt: stop now."""


def job_heartbeat(*, job_id: int, attempt: int) -> str:
    """Record that ``attempt`` of the job is alive in its worker; a :class:`Beat` value.

    Called by the worker process itself every :func:`beat_every` seconds while the job runs,
    whatever the job's code is doing, so a beat says the process lives, not that the job
    reported progress.
    """
    now = timezone.now()
    if Job.objects.filter(
        pk=job_id, attempts=attempt, status=Job.Status.RUNNING, cancel_requested=False
    ).update(heartbeat_at=now):
        return Beat.ALIVE
    row = Job.objects.filter(pk=job_id).values("status", "cancel_requested", "lost_at").first()
    return _beat_for(row)


def _beat_for(row: dict | None) -> str:
    if row is None:
        # Not visible from here (deleted, or a test's uncommitted row): nothing says stop;
        # storing the result will tell.
        return Beat.ORPHANED
    if row["cancel_requested"]:
        return Beat.STOP
    if row["status"] in (Job.Status.SUCCEEDED, Job.Status.CANCELLED):
        return Beat.STOP
    if row["status"] == Job.Status.FAILED and row["lost_at"] is None:
        return Beat.STOP  # failed for a reason of its own (another attempt's error)
    return Beat.ORPHANED


def job_report_progress(
    *,
    job_id: int,
    fraction: float,
    message: str = "",
    log: str = "",
    eta_seconds=None,
    attempt: int | None = None,
) -> None:
    """Store progress, append to the log tail, tell watching browsers; raise
    :class:`JobCancelled` if the job was cancelled or another attempt finished it.

    Progress never goes back within an attempt: a report below the stored fraction keeps it.
    A report of an attempt that is no longer the job's (``attempt`` given) is not stored.
    """
    fraction = min(max(float(fraction), 0.0), 1.0)
    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if job.cancel_requested or job.status == Job.Status.CANCELLED:
            raise JobCancelled(f"job {job_id} was cancelled")
        if attempt is not None and (job.attempts != attempt or job.status != Job.Status.RUNNING):
            if (
                _beat_for({"status": job.status, "cancel_requested": False, "lost_at": job.lost_at})
                == Beat.STOP
            ):
                raise JobCancelled(f"job {job_id} was finished by another attempt")
            return  # orphaned: the job's row belongs to another attempt now
        job.progress = max(job.progress, fraction)
        job.message = message[:200]
        job.eta_seconds = eta_seconds
        job.heartbeat_at = timezone.now()
        if log:
            job.log_tail = (job.log_tail + log.rstrip("\n") + "\n")[-LOG_TAIL_CHARS:]
        job.save(update_fields=["progress", "message", "eta_seconds", "heartbeat_at", "log_tail"])
    _broadcast(job)
    if job.parent_id:
        _update_parent_progress(job.parent_id)


ETA_AFTER_FRACTION = 0.02
"""No estimate of the time left before this much of a job is done (a guess, not a measure)."""
ETA_AFTER_S = 5.0
"""... nor before it has run this long."""


def eta_from(fraction: float, elapsed_s: float) -> float | None:
    """Seconds left at the rate measured so far, or None while too little is measured."""
    if fraction < ETA_AFTER_FRACTION or elapsed_s < ETA_AFTER_S or fraction >= 1.0:
        return None
    return elapsed_s * (1.0 - fraction) / fraction


def _update_parent_progress(parent_id: int) -> None:
    """A fanned-out job's progress is its children's mean (never going back), with the time
    left at the rate it has measured since it started; their beat is its heartbeat."""
    stats = Job.objects.filter(parent_id=parent_id).aggregate(
        mean=Avg("progress"), total=Count("id"), done=Count("id", filter=Q(status__in=Job.FINISHED))
    )
    parent = Job.objects.filter(pk=parent_id).only("progress", "started_at").first()
    if parent is None:
        return
    progress = max(parent.progress, min(stats["mean"] or 0.0, 0.99))
    elapsed = (timezone.now() - parent.started_at).total_seconds() if parent.started_at else 0.0
    Job.objects.filter(pk=parent_id, status=Job.Status.RUNNING).update(
        progress=progress,
        eta_seconds=eta_from(progress, elapsed),
        message=f"{stats['done']}/{stats['total']} parts done",
        heartbeat_at=timezone.now(),
    )
    _broadcast(Job.objects.get(pk=parent_id))


def job_fan_out(*, job: Job) -> list[Job]:
    """Split a running fanned-out job (an RL experiment, a reproduction) into the parts its
    kind plans (once) and queue the unfinished ones."""
    with transaction.atomic():
        Job.objects.select_for_update().get(pk=job.pk)
        children = list(job.children.order_by("pk"))
        if not children:
            for part in get_kind(job.kind).plan(job.settings):
                if not get_kind(part.kind).is_part:
                    raise ValueError(f"job kind {job.kind!r} planned a {part.kind!r}, not a part")
                children.append(job_create(kind=part.kind, settings=part.settings, parent=job))
        pending = [child for child in children if child.status == Job.Status.QUEUED]
        transaction.on_commit(lambda: [job_enqueue(job=child) for child in pending])
    # A cancelled parent: job_cancel has cancelled the queued children; their end gathers it.
    with contextlib.suppress(JobCancelled):
        job_report_progress(
            job_id=job.pk, fraction=0.0, message=f"0/{len(children)} parts done",
            log=f"split into {len(children)} parts on the {job.queue} queue",
        )  # fmt: skip
    if not pending and all(child.finished for child in children):
        transaction.on_commit(lambda: _queue_gather(job.pk))
    return children


def _queue_gather(parent_id: int) -> None:
    from jobs.tasks import gather_job

    queue = Job.objects.filter(pk=parent_id).values_list("queue", flat=True).first()
    gather_job.apply_async(args=[parent_id], queue=queue or broker.DEFAULT_QUEUE)


def _child_finished(job: Job) -> None:
    if (
        job.parent_id
        and not Job.objects.filter(parent_id=job.parent_id)
        .exclude(status__in=Job.FINISHED)
        .exists()
    ):
        transaction.on_commit(lambda: _queue_gather(job.parent_id))


def job_gather(*, parent_id: int) -> Job:
    """Finish a fanned-out job from its children with its kind's gather (idempotent)."""
    parent = Job.objects.get(pk=parent_id)
    if parent.finished:
        return parent
    children = list(parent.children.order_by("pk"))
    if any(not child.finished for child in children):
        return parent  # a late duplicate; the last child queues the gather again
    failed = [child for child in children if child.status == Job.Status.FAILED]
    if failed:
        reasons = "; ".join(
            f"part {child.pk}: {child.error.splitlines()[0] if child.error else '?'}"
            for child in failed
        )
        return job_fail(
            job_id=parent_id, error=f"{len(failed)} of {len(children)} parts failed: {reasons}"
        )
    if any(child.status == Job.Status.CANCELLED for child in children):
        return job_mark_cancelled(job_id=parent_id)
    parts = [
        FinishedPart(
            kind=child.kind,
            result=child.result,
            worker=child.worker,
            wall_s=(child.finished_at - child.started_at).total_seconds()
            if child.finished_at and child.started_at
            else 0.0,
        )
        for child in children
    ]
    artifact_dir = job_artifact_dir(job=parent)
    context = GatherContext(
        job_id=parent.pk,
        started_at=(parent.started_at or parent.created_at).timestamp(),
        artifact_dir=artifact_dir,
    )
    result = get_kind(parent.kind).gather(parent.settings, parts, context)
    return job_succeed(job_id=parent_id, result=result, artifact_dir=artifact_dir)


def job_artifact_dir(*, job: Job):
    """A fresh folder for the files of this attempt (a retried job starts from scratch)."""
    # On a filesystem storage the files are written in place; elsewhere (S3) into a local
    # folder, saved to the storage when the job succeeds (job_succeed).
    root = (
        Path(django_settings.MEDIA_ROOT)
        if media.is_local()
        else Path(django_settings.FILE_UPLOAD_TEMP_DIR)
    )
    folder = root / "jobs" / str(job.pk) / f"attempt-{job.attempts}"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    return folder


def job_succeed(
    *,
    job_id: int,
    result: dict,
    artifact_dir=None,
    follow_ups: Sequence[FollowUp] = (),
    attempt: int | None = None,
) -> Job:
    """Store the result, register the files the run wrote and queue its follow-up jobs, once.

    The first result to arrive is kept, whatever was decided meanwhile: a job whose worker
    was judged lost (queued again, or failed "worker lost") takes the result of the attempt
    that turned out alive, and its history says so; another attempt still running or queued
    is stopped. A job already succeeded, cancelled or failed for a reason of its own keeps
    what it has. The follow-ups' ids land in ``result["queued_jobs"]`` (kind -> id).
    """
    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if job.finished and not (job.status == Job.Status.FAILED and job.lost_at is not None):
            if attempt is not None and job.status == Job.Status.SUCCEEDED:
                logger.warning("job %s: a second result (attempt %s) ignored", job.pk, attempt)
                # the first result won: this one, whichever attempt sent it, is not kept
                _note(
                    job,
                    f"a result of attempt {attempt} arrived after the job had succeeded "
                    "and is not kept",
                )
                job.save(update_fields=["history"])
            return job  # results are written once
        now = timezone.now()
        late = attempt is not None and (job.attempts != attempt or job.status != Job.Status.RUNNING)
        if late:
            lost = f"{job.lost_at:%Y-%m-%d %H:%M:%S} UTC" if job.lost_at else "?"
            line = (
                f"worker was thought lost at {lost}, result of attempt {attempt} arrived at "
                f"{now:%Y-%m-%d %H:%M:%S} UTC and is kept"
            )
            other = ""  # the task of the attempt this result makes needless
            if job.status == Job.Status.RUNNING and job.attempts != attempt:
                line, other = line + f"; attempt {job.attempts} stopped", job.task_id
            elif job.status == Job.Status.QUEUED:
                line, other = line + "; the attempt queued again will not run", job.task_id
            _note(job, line, now)
            job.error = ""
            if other:
                transaction.on_commit(lambda: broker.revoke([other], terminate=True))
        if follow_ups:
            queued = {f.kind: job_create(kind=f.kind, settings=f.settings).pk for f in follow_ups}
            result = {**result, "queued_jobs": queued}
        job.result = json_safe(result)
        job.progress, job.eta_seconds, job.message = 1.0, None, "done"
        _finish(job, Job.Status.SUCCEEDED)
        if artifact_dir is not None:
            artifact_dir = Path(artifact_dir)
            paths = sorted(p for p in artifact_dir.iterdir() if p.is_file())
            if media.is_local():
                names = [p.relative_to(django_settings.MEDIA_ROOT).as_posix() for p in paths]
            else:
                names = media.store_folder(
                    artifact_dir, f"jobs/{job.pk}/{artifact_dir.name}"
                )  # each file saved to the storage; the local folder goes
                transaction.on_commit(lambda: shutil.rmtree(artifact_dir, ignore_errors=True))
            for path, name in zip(paths, names, strict=True):
                JobArtifact.objects.create(
                    job=job,
                    name=path.name,
                    file=name,
                    content_type=mimetypes.guess_type(path.name)[0] or "application/octet-stream",
                )
    return job


def json_safe(value):
    """``value`` with every NaN or infinity replaced by None (JSON has no NaN: PostgreSQL
    refuses it, and a browser's JSON.parse fails on it), tuples as lists; raises TypeError
    for anything JSON cannot hold."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if value is None or isinstance(value, str | int | bool):
        return value
    if hasattr(value, "item") and callable(value.item):  # a numpy scalar
        return json_safe(value.item())
    raise TypeError(f"a job result holds a {type(value).__name__}, which JSON cannot store")


def job_fail(*, job_id: int, error: str, attempt: int | None = None) -> Job:
    """Fail the job for a reason of its own (an error of its code, its plan, its gather).

    The first outcome to arrive wins: a job already finished keeps its outcome, and another
    attempt still running is stopped (its next beat says so).
    """
    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if not job.finished:
            if attempt is not None and job.attempts != attempt:
                _note(job, f"attempt {attempt} failed first; attempt {job.attempts} stopped")
            job.lost_at = None  # failed for its own reason, not because a worker was lost
            _finish(job, Job.Status.FAILED, error=error)
    return job


def job_mark_cancelled(*, job_id: int, attempt: int | None = None) -> Job:
    """Mark the job cancelled after its attempt stopped on a cancel. A job that succeeded or
    failed meanwhile (another attempt's outcome) keeps it, and its history says that
    ``attempt`` stopped; a cancel is already in the history."""
    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if not job.finished:
            _finish(job, Job.Status.CANCELLED, error="cancelled by staff")
        elif attempt is not None and job.status != Job.Status.CANCELLED:
            _note(job, f"attempt {attempt} stopped: the job had already {job.status}")
            job.save(update_fields=["history"])
    return job


def job_cancel(*, job: Job) -> Job:
    """Stop a job and its parts now: each is marked cancelled at once, the task of one
    running is revoked with its pool process stopped (the worker slot is free at once), and
    an attempt that goes on regardless stops at its next beat or progress check; queued ones
    never start. A result arriving afterwards is not kept."""
    now = timezone.now()
    with transaction.atomic():
        ids = [job.pk, *job.children.values_list("pk", flat=True)]
        open_jobs = list(
            Job.objects.select_for_update().filter(pk__in=ids).exclude(status__in=Job.FINISHED)
        )
        task_ids = []
        for open_job in open_jobs:
            started = open_job.status == Job.Status.RUNNING
            open_job.cancel_requested = True
            if open_job.task_id:
                task_ids.append(open_job.task_id)
            if started:
                _note(open_job, f"cancelled by staff during attempt {open_job.attempts}", now)
            error = "cancelled by staff" if started else "cancelled before it started"
            _finish(open_job, Job.Status.CANCELLED, error=error, now=now)
        transaction.on_commit(lambda: broker.revoke(task_ids, terminate=True))
    job.refresh_from_db()
    return job


def job_requeue_lost(*, older_than: timedelta = timedelta(minutes=2)) -> int:
    """Send again the tasks of jobs still queued after ``older_than`` whose message the
    broker no longer holds; returns how many.

    A queued job's message can vanish with its broker (a Redis restarted without
    persistence). One still waiting in a long queue (the parts of a big sweep) is left
    alone: a second message for it could start it twice at once on two workers.
    """
    cutoff = timezone.now() - older_than
    lost = list(Job.objects.filter(status=Job.Status.QUEUED, created_at__lt=cutoff))
    if not lost:
        return 0
    present = broker.task_ids_held({job.queue for job in lost})
    if present is None:
        return 0
    count = 0
    for job in lost:
        if job.task_id and job.task_id in present:
            continue
        logger.warning(
            "job %s still queued since %s and its message is gone: sending its task again",
            job.pk,
            job.created_at,
        )
        Job.objects.filter(pk=job.pk).update(task_id="")
        job.task_id = ""
        job_enqueue(job=job)
        count += 1
    return count


def job_reap_stale(
    *, older_than: timedelta | None = None, reason: str = "", active: set[str] | None = None
) -> int:
    """Queue again (or fail, once out of attempts) running jobs whose worker is gone;
    returns how many.

    Gone means both: no beat for ``older_than`` (default :func:`stale_after`), and Celery,
    asked over the broker, lists its task as running on no worker that answers (a frozen or
    killed worker does not answer; a busy one does). When the broker cannot be asked,
    nobody is declared dead. ``active``: the running task ids, if already asked.

    A fanned-out job is alive while any of its parts is queued or running (parts can wait
    in a long queue without a beat); a part that is lost is reaped itself.
    """
    now = timezone.now()
    cutoff = now - (stale_after() if older_than is None else older_than)
    unfinished_parts = Job.objects.filter(parent=OuterRef("pk")).exclude(status__in=Job.FINISHED)
    stale = list(
        Job.objects.filter(status=Job.Status.RUNNING, heartbeat_at__lt=cutoff).exclude(
            Exists(unfinished_parts)
        )
    )
    for parent in [job for job in stale if job.children.exists()]:
        # Every part is finished and the gather never came (its message was lost with a
        # broker): send it again; the gather is idempotent.
        stale.remove(parent)
        Job.objects.filter(pk=parent.pk).update(heartbeat_at=now)
        logger.warning("job %s: its parts are finished, gathering them again", parent.pk)
        transaction.on_commit(lambda pk=parent.pk: _queue_gather(pk))
    if not stale:
        return 0
    if active is None:
        active = broker.active_task_ids()
    if active is None:
        logger.warning("%s job(s) without a beat, but the broker cannot be asked", len(stale))
        return 0
    count = 0
    for candidate in stale:
        if candidate.task_id and candidate.task_id in active and not _stopped_here(candidate):
            logger.warning(
                "job %s: no beat since %s, but its task runs on a worker: left running",
                candidate.pk, candidate.heartbeat_at,
            )  # fmt: skip
            continue
        count += _reap(candidate.pk, cutoff=cutoff, reason=reason, now=now)
    return count


def _stopped_here(job: Job) -> bool:
    """Whether the process running ``job`` is on this machine and stopped (SIGSTOP): its
    worker's main process still lists the task, but the process doing it is frozen."""
    import socket

    host, _, pid = job.worker.rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return False
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False  # gone: its worker's main process will notice and redeliver
    return stat.rsplit(")", 1)[-1].split()[0] in ("T", "t")


def _reap(job_id: int, *, cutoff, reason: str, now) -> int:
    with transaction.atomic():
        # skip_locked: a row another session holds is left for a later round instead of
        # waited on. Its holder may be the very process found out here, frozen inside a
        # transaction: the reaper would wait for ever (PostgreSQL ends such a session after
        # the threshold, settings' idle_in_transaction_session_timeout). SQLite locks no rows.
        job = Job.objects.select_for_update(skip_locked=True).filter(pk=job_id).first()
        if job is None:
            logger.info("job %s: its row is locked by another session; tried next round", job_id)
            return 0
        if job.status != Job.Status.RUNNING or not job.heartbeat_at or job.heartbeat_at >= cutoff:
            return 0  # it beat, finished or was reaped meanwhile
        why = reason or (
            f"worker {job.worker or '?'} thought lost (no beat since "
            f"{job.heartbeat_at:%Y-%m-%d %H:%M:%S} UTC, its task runs on no worker)"
        )
        job.lost_at = now
        if job.attempts < job.max_attempts:
            _note(job, f"{why}: attempt {job.attempts} given up, queued again", now)
            job.status = Job.Status.QUEUED
            job.message = f"queued again after attempt {job.attempts}: {why}"[:200]
            job.save()
            transaction.on_commit(lambda: job_enqueue(job=job))
            transaction.on_commit(lambda: _broadcast(job))
        else:
            _note(job, f"{why}: attempt {job.attempts} of {job.max_attempts}, none left", now)
            _finish(
                job,
                Job.Status.FAILED,
                error=f"{why}; gave up after {job.attempts} attempts (a result that still "
                "arrives is kept)",
                now=now,
            )
    logger.warning("job %s reaped: %s", job_id, why)
    return 1


def job_recover_interrupted() -> int:
    """Queue again, as a new attempt, the jobs that were running when the platform (or
    their worker) stopped: no beat for a few beat periods and their task on no worker that
    answers. Run by every worker as it starts (:mod:`jobs.tasks`), so stopping ``make run``
    for an update loses no job; returns how many."""
    return job_reap_stale(
        older_than=timedelta(seconds=3 * beat_every()),
        reason="the platform stopped while it ran (no worker runs its task)",
    )


def _finish(job: Job, status: str, *, error: str = "", now=None) -> None:
    job.status = status
    job.error = error
    job.finished_at = now or timezone.now()
    job.save()
    transaction.on_commit(lambda: _broadcast(job))
    _child_finished(job)


def job_event(job: Job) -> dict:
    """The JSON a browser receives about a job (on connect and on every change)."""
    return {
        "id": job.pk,
        "kind": job.kind,
        "status": job.status,
        "progress": job.progress,
        "message": job.message,
        "eta_seconds": job.eta_seconds,
        "log_tail": job.log_tail[-1500:],
        "error": job.error,
        "attempts": job.attempts,
        "history": job.history,
        "worker": job.worker,
        "finished": job.finished,
    }


def _broadcast(job: Job) -> None:
    """Send the job's state to its Channels group; progress must never fail the job."""
    try:
        layer = get_channel_layer()
        if layer is not None:
            async_to_sync(layer.group_send)(
                job.group_name, {"type": "job.update", "job": job_event(job)}
            )
    except Exception:  # noqa: BLE001 - a missing viewer or a Redis hiccup is not a job error
        logger.debug("could not broadcast progress of job %s", job.pk, exc_info=True)


# --------------------------------------------------------------------------- API tokens
API_TOKEN_PREFIX = "errpj_"
"""Every jobs-API token starts with this, so a leaked one is recognisable (and told apart
from a rig token) at a glance."""


def api_token_create(*, user, name: str) -> tuple[ApiToken, str]:
    """A new jobs-API token of staff ``user``; returns it in clear text, shown only once."""
    import secrets

    from core.api_edge import hash_token

    if not (user.is_active and user.is_staff):
        raise ValueError(f"user {user.get_username()!r} is not active staff: no API token")
    name = name.strip()[:100] or "API token"
    token = API_TOKEN_PREFIX + secrets.token_urlsafe(32)
    row = ApiToken.objects.create(
        user=user, name=name, token_hash=hash_token(token), token_prefix=token[:8]
    )
    return row, token


def api_token_user(*, token: str):
    """The active staff user of an active token, or None."""
    from core.api_edge import hash_token

    if not token.startswith(API_TOKEN_PREFIX):
        return None
    row = (
        ApiToken.objects.select_related("user")
        .filter(token_hash=hash_token(token), active=True)
        .first()
    )
    if row is None or not (row.user.is_active and row.user.is_staff):
        return None
    ApiToken.objects.filter(pk=row.pk).update(last_used_at=timezone.now())
    return row.user
