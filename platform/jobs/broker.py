"""Everything the platform knows about its broker: the queue names, kombu's Redis layout, and
asking the workers what they do. Nothing else reads Redis keys or names a queue.

Importable without Django settings; the functions that talk to Redis or the workers take the
Redis URL or read the settings when called. ``errp serve`` is told the queues by
``manage.py job_queues`` (it imports nothing of the platform).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable

logger = logging.getLogger(__name__)

DEFAULT_QUEUE = "default"
"""Short jobs (decoders, zero-shot, demo lab, diagnostics) and the health check's ping."""
RL_QUEUE = "rl"
"""Long jobs (RL experiments, reproductions, their parts): a sweep waits in its own line, so
decoder jobs are not stuck behind it."""
JOB_QUEUES = (DEFAULT_QUEUE, RL_QUEUE)
"""Every queue a job may be sent to (``jobs.kinds.JobKind.queue``); each needs a consumer."""
WORKER_POOLS = {
    DEFAULT_QUEUE: ("ERRP_WORKER_CONCURRENCY", 2),
    RL_QUEUE: ("ERRP_RL_WORKER_CONCURRENCY", 1),
}
"""Pool processes of the worker ``errp serve`` starts for each queue: (environment variable,
default). Two on ``default``: a long decoder job still leaves one for short tasks (the health
round trip); one on ``rl``."""


def worker_pools() -> dict[str, int]:
    """Each job queue and the pool size of its worker, what ``manage.py job_queues`` tells
    ``errp serve`` (the supervisor is told its queues; it does not import them)."""
    import os

    return {
        queue: int(os.environ.get(var, default)) for queue, (var, default) in WORKER_POOLS.items()
    }


def configure_celery(app) -> None:
    """Give the Celery app the default queue (tasks sent without a queue: the health ping);
    run from ``jobs.apps.JobsConfig.ready`` so config names no queue of its own."""
    app.conf.task_default_queue = DEFAULT_QUEUE


# kombu's Redis transport keeps priority levels in lists "<queue>\x06\x16<priority>" beside
# the plain "<queue>" list, and the messages delivered but not yet acknowledged in a hash.
_PRIORITY_SEPARATOR = "\x06\x16"
_PRIORITY_LEVELS = (3, 6, 9)
_UNACKED_HASH = "unacked"


def _client(redis_url: str | None, timeout: float):
    import redis

    if redis_url is None:
        from django.conf import settings

        redis_url = settings.REDIS_URL
    return redis.Redis.from_url(redis_url, socket_timeout=timeout, socket_connect_timeout=timeout)


def task_ids_held(queues: Iterable[str], *, redis_url: str | None = None) -> set[str] | None:
    """Ids of the task messages the broker holds for ``queues``: waiting in the queue lists,
    or delivered to a worker and not yet acknowledged. None when Redis cannot be read (then
    nothing is known to be lost)."""
    client = _client(redis_url, 2)
    ids: set[str] = set()
    try:
        for queue in queues:
            names = (queue, *(f"{queue}{_PRIORITY_SEPARATOR}{p}" for p in _PRIORITY_LEVELS))
            for name in names:
                for raw in client.lrange(name, 0, -1):
                    ids.add(json.loads(raw).get("headers", {}).get("id", ""))
        for raw in client.hvals(_UNACKED_HASH):
            payload = json.loads(raw)
            message = payload[0] if isinstance(payload, list) and payload else {}
            ids.add(message.get("headers", {}).get("id", ""))
    except Exception:  # noqa: BLE001 - unknown broker state: send nothing again
        logger.warning("could not read the broker's queues", exc_info=True)
        return None
    finally:
        client.close()
    return ids


def queue_lengths(*, redis_url: str | None = None) -> dict[str, int | None]:
    """Messages waiting in each job queue (None: Redis could not be read)."""
    client = _client(redis_url, 1)
    try:
        return {queue: int(client.llen(queue)) for queue in JOB_QUEUES}
    except Exception:  # noqa: BLE001 - unknown, shown as such
        return dict.fromkeys(JOB_QUEUES)
    finally:
        client.close()


def inspect_workers(*, timeout: float = 1.0, details: bool = True) -> dict:
    """Ask every worker that answers within ``timeout`` s what it is and does.

    Over a fresh broker connection, not the pool's: a pooled one may be dead after a Redis
    restart, and a status page must never hang on a worker. Raises what the broker raises.

    Returns
    -------
    dict
        ``names`` (sorted worker names), ``queues`` (name -> consumed queue names), and with
        ``details`` also ``stats``, ``active`` and ``reserved`` (Celery's inspect replies).
    """
    from config.celery import app

    out: dict = {"names": [], "queues": {}, "stats": {}, "active": {}, "reserved": {}}
    with app.connection_for_write() as connection:
        replies = app.control.ping(timeout=timeout, connection=connection) or []
        out["names"] = sorted(name for reply in replies for name in reply)
        if not out["names"]:
            return out
        inspect = app.control.inspect(
            destination=out["names"], timeout=timeout, connection=connection,
            limit=len(out["names"]),
        )  # fmt: skip
        active_queues = inspect.active_queues() or {}
        out["queues"] = {
            name: sorted(q["name"] for q in queues or [] if "name" in q)
            for name, queues in active_queues.items()
        }
        if details:
            out["stats"] = inspect.stats() or {}
            out["active"] = inspect.active() or {}
            out["reserved"] = inspect.reserved() or {}
    return out


def lease(name: str, seconds: float, *, redis_url: str | None = None) -> bool:
    """Take the lease ``name`` for ``seconds`` if nobody holds it (Redis ``SET NX EX``): True
    when taken. Unreachable Redis: False (nothing to coordinate with, nothing done)."""
    client = _client(redis_url, 2)
    try:
        return bool(client.set(f"errp:lease:{name}", "1", nx=True, ex=max(int(seconds), 1)))
    except Exception:  # noqa: BLE001 - no broker, no lease
        logger.warning("could not take the lease %s", name, exc_info=True)
        return False
    finally:
        client.close()


def release(name: str, *, redis_url: str | None = None) -> None:
    """Give the lease ``name`` back (tests; an operator forcing a run)."""
    client = _client(redis_url, 2)
    try:
        client.delete(f"errp:lease:{name}")
    finally:
        client.close()


def active_task_ids(*, timeout: float = 1.5) -> set[str] | None:
    """Ids of the tasks the workers that answer within ``timeout`` s are running now, or
    None when the broker cannot be asked (then nobody is known to be gone).

    A worker's main process answers while its pool runs a task, so a busy worker answers;
    a frozen (SIGSTOP) or killed one does not, and its tasks are missing from the set.
    Over a fresh connection, as :func:`inspect_workers`.
    """
    from config.celery import app

    try:
        with app.connection_for_write() as connection:
            replies = app.control.inspect(timeout=timeout, connection=connection).active()
    except Exception:  # noqa: BLE001 - an unreachable broker: ask again next period
        logger.warning("could not ask the workers what they run", exc_info=True)
        return None
    return {
        task.get("id", "")
        for tasks in (replies or {}).values()
        for task in tasks or []
        if isinstance(task, dict)
    }


def revoke(task_ids: Iterable[str], *, terminate: bool = False) -> None:
    """Tell the workers not to run these tasks; with ``terminate`` also stop the pool
    process running one now (a cancelled job's slot is free at once, whatever its code is
    doing). Never raises: the job row, not the broker, says the job is over."""
    from config.celery import app

    for task_id in task_ids:
        try:
            app.control.revoke(task_id, terminate=terminate, signal="SIGTERM")
        except Exception:  # noqa: BLE001 - the cooperative check stops it at its next beat
            logger.warning("could not revoke task %s", task_id, exc_info=True)
