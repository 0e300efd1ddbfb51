"""Writes and actions of the jobs app (HackSoft style: keyword-only, one purpose each, atomic).

A job's life: :func:`job_create` (queued, its task sent after the transaction commits) ->
:func:`job_claim` by a worker (running) -> :func:`job_report_progress` while it runs ->
:func:`job_succeed` / :func:`job_fail` / cancelled. Every transition is guarded by the current
status, so a task delivered twice (late acks, a worker lost mid-task) never runs a finished job
again, and a job never stays "running" forever (:func:`job_reap_stale`).
"""

from __future__ import annotations

import contextlib
import logging
import secrets
import time
from datetime import timedelta

from asgiref.sync import async_to_sync
from django.db import transaction
from django.utils import timezone

from jobs.models import Job

logger = logging.getLogger(__name__)

QUEUE_OF_KIND = {
    Job.Kind.RL: "rl",
    Job.Kind.RL_RUN: "rl",
    Job.Kind.REPRODUCE: "rl",
    Job.Kind.REPRODUCE_DECODING: "rl",
}
FAN_OUT_KINDS = (Job.Kind.RL, Job.Kind.REPRODUCE)
"""Kinds whose job becomes child jobs (gathered by the last to finish) instead of running."""
LOG_TAIL_CHARS = 4000
STALE_AFTER = timedelta(minutes=10)  # no heartbeat for this long: the worker is gone


class JobCancelled(Exception):
    """Raised inside a running job when staff asked to cancel it."""


def job_create(*, kind: str, settings: dict, user=None, parent: Job | None = None) -> Job:
    """Record a job and queue its task once the surrounding transaction commits."""
    if kind not in Job.Kind.values:
        raise ValueError(f"unknown job kind {kind!r}; expected one of {sorted(Job.Kind.values)}")
    from jobs.runners import validate_settings

    clean = validate_settings(kind, settings)
    with transaction.atomic():
        job = Job.objects.create(
            kind=kind,
            settings=clean,
            created_by=user if getattr(user, "is_authenticated", False) else None,
            parent=parent,
            queue=QUEUE_OF_KIND.get(kind, "default"),
        )
        if parent is None:
            transaction.on_commit(lambda: job_enqueue(job=job))
    return job


def job_enqueue(*, job: Job) -> None:
    from jobs.tasks import run_job

    result = run_job.apply_async(args=[job.pk], queue=job.queue)
    Job.objects.filter(pk=job.pk, task_id="").update(task_id=result.id)


def job_claim(*, job_id: int, task_id: str, worker: str = "") -> Job | None:
    """Mark the job running for this task; None when there is nothing to run.

    Nothing to run: the job is finished, or cancelled before it started. A job found
    "running" is a redelivery after its worker was lost: it is run again until
    ``max_attempts`` is reached, then marked failed with the reason.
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
        if job.attempts >= job.max_attempts:
            _finish(
                job,
                Job.Status.FAILED,
                error=f"gave up after {job.attempts} attempts: the worker running it was lost",
                now=now,
            )
            return None
        job.status = Job.Status.RUNNING
        job.attempts += 1
        job.task_id = task_id
        job.worker = worker[:200]
        job.started_at = job.started_at or now
        job.heartbeat_at = now
        job.save(
            update_fields=["status", "attempts", "task_id", "worker", "started_at", "heartbeat_at"]
        )
    _broadcast(job)
    return job


def job_report_progress(
    *, job_id: int, fraction: float, message: str = "", log: str = "", eta_seconds=None
) -> None:
    """Store progress, append to the log tail, tell watching browsers; raise if cancelled."""
    fraction = min(max(float(fraction), 0.0), 1.0)
    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if job.cancel_requested:
            raise JobCancelled(f"job {job_id} was cancelled")
        job.progress = fraction
        job.message = message[:200]
        job.eta_seconds = eta_seconds
        job.heartbeat_at = timezone.now()
        if log:
            job.log_tail = (job.log_tail + log.rstrip("\n") + "\n")[-LOG_TAIL_CHARS:]
        job.save(update_fields=["progress", "message", "eta_seconds", "heartbeat_at", "log_tail"])
    _broadcast(job)
    if job.parent_id:
        _update_parent_progress(job.parent_id)


def _update_parent_progress(parent_id: int) -> None:
    """A fanned-out job's progress is its children's mean; their beat is its heartbeat."""
    from django.db.models import Avg, Count, Q

    stats = Job.objects.filter(parent_id=parent_id).aggregate(
        mean=Avg("progress"), total=Count("id"), done=Count("id", filter=Q(status__in=Job.FINISHED))
    )
    Job.objects.filter(pk=parent_id, status=Job.Status.RUNNING).update(
        progress=min(stats["mean"] or 0.0, 0.99),
        message=f"{stats['done']}/{stats['total']} parts done",
        heartbeat_at=timezone.now(),
    )
    parent = Job.objects.filter(pk=parent_id).first()
    if parent is not None:
        _broadcast(parent)


def _fan_out_specs(job: Job) -> list[tuple[str, dict]]:
    """The children of a fanned-out job: ``(kind, settings)`` each."""
    if job.kind == Job.Kind.REPRODUCE:
        from jobs.reproduce import fan_out_specs

        return fan_out_specs(job.settings)
    from jobs.runners import rl_plan

    experiments = job.settings["experiments"]
    return [
        (
            Job.Kind.RL_RUN,
            {
                "runs": [[experiments[i], seed] for i, seed in chunk],
                "indices": [i for i, _ in chunk],
            },
        )
        for chunk in rl_plan(job.settings)
    ]


def job_fan_out(*, job: Job) -> list[Job]:
    """Split a running RL experiment or reproduction into child jobs (once) and queue the
    unfinished ones."""
    with transaction.atomic():
        Job.objects.select_for_update().get(pk=job.pk)
        children = list(job.children.order_by("pk"))
        if not children:
            for kind, settings in _fan_out_specs(job):
                children.append(job_create(kind=kind, settings=settings, parent=job))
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

    gather_job.apply_async(args=[parent_id], queue="rl")


def _child_finished(job: Job) -> None:
    if (
        job.parent_id
        and not Job.objects.filter(parent_id=job.parent_id)
        .exclude(status__in=Job.FINISHED)
        .exists()
    ):
        transaction.on_commit(lambda: _queue_gather(job.parent_id))


def job_gather(*, parent_id: int) -> Job:
    """Finish a fanned-out job from its children (idempotent)."""
    from jobs.runners import rl_gather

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
    if parent.kind == Job.Kind.REPRODUCE:
        from jobs.reproduce import gather

        result, artifact_dir = gather(parent, children)
        return job_succeed(job_id=parent_id, result=result, artifact_dir=artifact_dir)
    return job_succeed(
        job_id=parent_id, result=rl_gather(parent.settings, [c.result for c in children])
    )


def job_artifact_dir(*, job: Job):
    """A fresh folder for the files of this attempt (a retried job starts from scratch)."""
    import shutil
    from pathlib import Path

    from django.conf import settings

    from core import media

    # On a filesystem storage the files are written in place; elsewhere (S3) into a local
    # folder, saved to the storage when the job succeeds (job_succeed).
    root = Path(settings.MEDIA_ROOT) if media.is_local() else Path(settings.FILE_UPLOAD_TEMP_DIR)
    folder = root / "jobs" / str(job.pk) / f"attempt-{job.attempts}"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    return folder


def job_succeed(*, job_id: int, result: dict, artifact_dir=None) -> Job:
    """Store the result and register the files the run wrote, once."""
    import mimetypes
    import shutil
    from pathlib import Path

    from django.conf import settings

    from core import media
    from jobs.models import JobArtifact

    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if job.finished:  # a duplicate delivery finished it already: results are written once
            return job
        job.result = result
        job.progress = 1.0
        _finish(job, Job.Status.SUCCEEDED)
        if artifact_dir is not None:
            artifact_dir = Path(artifact_dir)
            paths = sorted(p for p in artifact_dir.iterdir() if p.is_file())
            if media.is_local():
                names = [p.relative_to(settings.MEDIA_ROOT).as_posix() for p in paths]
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


def job_fail(*, job_id: int, error: str) -> Job:
    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if not job.finished:
            _finish(job, Job.Status.FAILED, error=error)
    return job


def job_mark_cancelled(*, job_id: int) -> Job:
    with transaction.atomic():
        job = Job.objects.select_for_update().get(pk=job_id)
        if not job.finished:
            _finish(job, Job.Status.CANCELLED, error="cancelled by staff")
    return job


def job_cancel(*, job: Job) -> Job:
    """Ask a job (and its children) to stop: queued ones never start, running ones stop at
    their next progress report."""
    from config.celery import app

    with transaction.atomic():
        ids = [job.pk, *job.children.values_list("pk", flat=True)]
        Job.objects.filter(pk__in=ids).exclude(status__in=Job.FINISHED).update(
            cancel_requested=True
        )
        queued = Job.objects.filter(pk__in=ids, status=Job.Status.QUEUED)
        task_ids = [t for t in queued.values_list("task_id", flat=True) if t]
        for queued_job in queued:
            _finish(queued_job, Job.Status.CANCELLED, error="cancelled before it started")
    for task_id in task_ids:
        app.control.revoke(task_id)
    job.refresh_from_db()
    return job


def _task_ids_in_broker(queues: set[str]) -> set[str] | None:
    """Ids of the task messages Redis holds for ``queues``: waiting in the queue lists, or
    delivered to a worker and not yet acknowledged (kombu's ``unacked`` hash). None when
    Redis cannot be read (then nothing is known to be lost)."""
    import json

    import redis
    from django.conf import settings

    client = redis.Redis.from_url(settings.REDIS_URL, socket_timeout=2, socket_connect_timeout=2)
    ids: set[str] = set()
    try:
        for queue in queues:
            # kombu keeps priority levels in lists named "<queue>\x06\x16<priority>"
            for name in (queue, *(f"{queue}\x06\x16{p}" for p in (3, 6, 9))):
                for raw in client.lrange(name, 0, -1):
                    ids.add(json.loads(raw).get("headers", {}).get("id", ""))
        for raw in client.hvals("unacked"):
            payload = json.loads(raw)
            message = payload[0] if isinstance(payload, list) and payload else {}
            ids.add(message.get("headers", {}).get("id", ""))
    except Exception:  # noqa: BLE001 - unknown broker state: send nothing again
        logger.warning("could not read the broker's queues", exc_info=True)
        return None
    finally:
        client.close()
    return ids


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
    present = _task_ids_in_broker({job.queue for job in lost})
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


def job_reap_stale(*, older_than: timedelta = STALE_AFTER) -> int:
    """Fail running jobs whose worker stopped sending heartbeats; returns how many."""
    cutoff = timezone.now() - older_than
    stale = Job.objects.filter(status=Job.Status.RUNNING, heartbeat_at__lt=cutoff)
    count = 0
    for job in stale:
        job_fail(
            job_id=job.pk,
            error=f"no heartbeat since {job.heartbeat_at:%Y-%m-%d %H:%M:%S} UTC: worker lost",
        )
        count += 1
    return count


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
        "worker": job.worker,
        "finished": job.finished,
    }


def _broadcast(job: Job) -> None:
    """Send the job's state to its Channels group; progress must never fail the job."""
    try:
        from channels.layers import get_channel_layer

        layer = get_channel_layer()
        if layer is not None:
            async_to_sync(layer.group_send)(
                job.group_name, {"type": "job.update", "job": job_event(job)}
            )
    except Exception:  # noqa: BLE001 - a missing viewer or a Redis hiccup is not a job error
        logger.debug("could not broadcast progress of job %s", job.pk, exc_info=True)


def job_roundtrip(*, timeout: float = 5.0) -> dict:
    """Queue the ``ping`` job and wait for a worker's answer.

    Returns
    -------
    dict
        ``ok``, ``ms`` (round-trip wall time in milliseconds), ``worker`` (host name) and,
        on failure, ``error``.
    """
    import json

    import redis
    from django.conf import settings

    from jobs.tasks import ping

    nonce = secrets.token_hex(8)
    reply_to = f"errp:ping:{nonce}"
    started = time.perf_counter()
    client = redis.Redis.from_url(settings.REDIS_URL, socket_timeout=timeout + 1)
    try:
        ping.apply_async(args=[nonce, reply_to], ignore_result=True)
        reply = client.blpop([reply_to], timeout=max(int(round(timeout)), 1))
    except Exception as error:  # noqa: BLE001 - reported, not raised: this is a health probe
        return {"ok": False, "error": f"{type(error).__name__}: {error}"}
    finally:
        client.close()
    if reply is None:
        return {
            "ok": False,
            "error": f"no worker ran the ping job within {timeout:g} s (all busy, or none)",
        }
    result = json.loads(reply[1])
    elapsed_ms = (time.perf_counter() - started) * 1000
    if result.get("nonce") != nonce:
        return {"ok": False, "error": "the worker answered with another job's nonce"}
    return {
        "ok": True,
        "ms": round(elapsed_ms, 1),
        "worker": result["hostname"],
        "worker_platform_system": result["platform_system"],
    }
