"""What the Celery workers are doing (a reader, Flower-style): who is online, which queues each
consumes, its pool, the tasks it runs and holds, and how many jobs each has finished.

The workers are asked through :func:`jobs.broker.inspect_workers` (a fresh connection, a
short timeout: a page must never hang on a worker).
"""

from __future__ import annotations

import time

from django.db.models import Count

from jobs.broker import inspect_workers
from jobs.models import Job

TIMEOUT_S = 1.0


def _job_id(task: dict) -> int | None:
    """The job id a ``run_job`` / ``gather_job`` task carries (its only argument)."""
    args = task.get("args")
    if isinstance(args, list | tuple) and len(args) == 1 and isinstance(args[0], int):
        return args[0]
    return None


def _task_row(task: dict) -> dict:
    started = task.get("time_start")
    return {
        "id": task.get("id", ""),
        "name": task.get("name") or task.get("type", ""),
        "job": _job_id(task) if "jobs.tasks" in (task.get("name") or "") else None,
        "queue": (task.get("delivery_info") or {}).get("routing_key", ""),
        "running_s": round(time.time() - started, 1) if isinstance(started, int | float) else None,
    }


def workers_overview(*, timeout: float = TIMEOUT_S) -> dict:
    """Every worker that answers within ``timeout`` seconds, with what it is doing.

    Returns
    -------
    dict
        ``ok`` (False with ``error`` when the broker cannot be reached), ``ms``, ``workers``:
        a list of ``{name, host, queues, pool: {implementation, size, processes},
        active: [task rows], reserved: [task rows], tasks_total (by task name, since the
        worker started), jobs: {succeeded, failed, cancelled} (jobs its current pool
        processes ran, from the job records)}``, and ``by_process``: finished jobs per
        ``host:pid`` that ran them (every process, past ones included).
    """
    started = time.perf_counter()
    try:
        replies = inspect_workers(timeout=timeout)
    except Exception as error:  # noqa: BLE001 - a status page reports, it never raises
        return {
            "ok": False,
            "error": f"{type(error).__name__}: {error}",
            "workers": [],
            "by_process": [],
            "ms": round((time.perf_counter() - started) * 1000, 1),
        }
    names, stats = replies["names"], replies["stats"]
    active, reserved = replies["active"], replies["reserved"]
    workers: list[dict] = []
    by_process = list(
        Job.objects.filter(status__in=Job.FINISHED)
        .exclude(worker="")
        .values("worker", "status")
        .annotate(n=Count("id"))
        .order_by("worker", "status")
    )
    for name in names:
        info = stats.get(name, {})
        pool = info.get("pool", {}) or {}
        host = name.split("@", 1)[1] if "@" in name else name
        processes = [int(p) for p in pool.get("processes", []) if isinstance(p, int)]
        mine = {f"{host}:{pid}" for pid in processes}
        if not mine and isinstance(info.get("pid"), int):  # solo / threads pools
            mine = {f"{host}:{info['pid']}"}
        jobs = {"succeeded": 0, "failed": 0, "cancelled": 0}
        for row in by_process:
            if row["worker"] in mine:
                jobs[row["status"]] = jobs.get(row["status"], 0) + row["n"]
        workers.append(
            {
                "name": name,
                "host": host,
                "pid": info.get("pid"),
                "queues": replies["queues"].get(name, []),
                "pool": {
                    "implementation": str(pool.get("implementation", "")).rsplit(":", 1)[-1],
                    "size": pool.get("max-concurrency"),
                    "processes": processes,
                },
                "prefetch_count": info.get("prefetch_count"),
                "uptime_s": info.get("uptime"),
                "tasks_total": info.get("total", {}),
                "active": [_task_row(t) for t in active.get(name, [])],
                "reserved": [_task_row(t) for t in reserved.get(name, [])],
                "jobs": jobs,
            }
        )
    return {
        "ok": True,
        "workers": workers,
        "by_process": by_process,
        "ms": round((time.perf_counter() - started) * 1000, 1),
    }


def web_overview() -> dict:
    """The web processes serving the platform, every host's (their heartbeats in Redis,
    read by ``core.health.web_processes``): ``ok``, ``processes`` (``host``, ``pid``,
    ``name``, ``listen``, ``up_s``) or ``error``."""
    import redis

    from core.health import web_processes

    try:
        found = web_processes()
    except redis.RedisError as error:
        return {"ok": False, "error": f"{type(error).__name__}: {error}", "processes": []}
    now = time.time()
    for process in found:
        started = process.get("started_at")
        process["up_s"] = round(now - started) if isinstance(started, int | float) else None
    return {"ok": True, "processes": found}
