"""Health checks of every part the platform needs (selectors: they only read).

Each check returns a dict with ``ok`` (bool), ``ms`` (how long the check took) and details or
an ``error``; :func:`platform_health` gathers them. A part that depends on another that is
down (the worker on Redis) is reported as down with the reason, without waiting for timeouts.
"""

from __future__ import annotations

import platform
import secrets
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from asgiref.sync import async_to_sync
from django.conf import settings
from django.db import connection


def _timed(check: Callable[[], dict]) -> dict:
    started = time.perf_counter()
    try:
        result = check()
    except Exception as error:  # noqa: BLE001 - a health page reports failures, it never raises
        result = {"ok": False, "error": f"{type(error).__name__}: {error}"}
    result.setdefault("ok", True)
    result["ms"] = round((time.perf_counter() - started) * 1000, 1)
    return result


def check_database() -> dict:
    """A read, then a write probe with a short timeout: a database that answers reads but
    cannot take a write (SQLite locked by a stuck writer, a read-only PostgreSQL) is down."""
    with connection.cursor() as cursor:
        cursor.execute("SELECT 1")
        cursor.fetchone()
    report = {"vendor": connection.vendor, "name": str(settings.DATABASES["default"]["NAME"])}
    error = _write_probe()
    if error:
        report.update(ok=False, error=error)
    return report


def _write_probe() -> str | None:
    """None when the database would take a write within ``HEALTH_DB_WRITE_TIMEOUT_S``, else
    what stopped it. Nothing is written: the write lock is taken, then given back."""
    timeout = float(getattr(settings, "HEALTH_DB_WRITE_TIMEOUT_S", 1.0))
    if connection.in_atomic_block:
        return None  # inside a transaction of our own (a test's): our own lock, no probe
    if connection.vendor == "sqlite":
        import sqlite3

        name = str(settings.DATABASES["default"]["NAME"])
        if not name or name.startswith(":memory:") or "mode=memory" in name:
            return None
        # A connection of its own, so the probe waits at most `timeout` (the platform's
        # connections wait 20 s for a turn) and never holds the platform's writer turn.
        probe = sqlite3.connect(name, timeout=timeout, isolation_level=None)
        try:
            probe.execute("BEGIN IMMEDIATE")
            probe.execute("ROLLBACK")
        except sqlite3.OperationalError as error:
            return f"the database takes no write within {timeout:g} s ({error})"
        finally:
            probe.close()
        return None
    if connection.vendor == "postgresql":
        from django.db import DatabaseError, transaction

        try:
            with transaction.atomic(), connection.cursor() as cursor:
                cursor.execute(f"SET LOCAL statement_timeout = {int(timeout * 1000)}")
                cursor.execute(f"SET LOCAL lock_timeout = {int(timeout * 1000)}")
                cursor.execute("SELECT txid_current()")  # needs a writable primary
        except DatabaseError as error:
            return f"the database takes no write within {timeout:g} s ({error})"
    return None


def check_disk() -> dict:
    """Free space where uploads, job files and the database live, against
    ``HEALTH_MIN_FREE_MB``: a platform that cannot store is not "ok"."""
    import shutil

    minimum = float(getattr(settings, "HEALTH_MIN_FREE_MB", 1024))
    places = {"var": settings.VAR_DIR, "media": settings.MEDIA_ROOT}
    report: dict = {"min_free_mb": minimum, "free_mb": {}}
    short = []
    for label, folder in places.items():
        existing = next(p for p in (Path(folder), *Path(folder).parents) if p.exists())
        free_mb = shutil.disk_usage(existing).free / 1024**2
        report["free_mb"][label] = round(free_mb, 1)
        if free_mb < minimum:
            short.append(f"{label} ({folder}): {free_mb:.0f} MB free")
    if short:
        report.update(
            ok=False, error=f"disk nearly full, under {minimum:g} MB free: {'; '.join(short)}"
        )
    return report


def check_redis() -> dict:
    import redis

    client = redis.Redis.from_url(settings.REDIS_URL, socket_timeout=1, socket_connect_timeout=1)
    info = client.info("server")
    return {"version": info.get("redis_version"), "port": info.get("tcp_port")}


_WORKER_VIEW_KEY = "errp:health:worker-view"
_WORKER_VIEW_LEASE = "errp:health:worker-view-lease"


def worker_view() -> dict:
    """The workers' answers to ``jobs.broker.inspect_workers``, asked for at most once per
    ``HEALTH_WORKERS_CACHE_S`` seconds across every web process (those broadcasts cost every
    worker a reply and the caller up to a second): the view is kept in Redis, and one process
    at a time (a lease) asks while the others wait for its answer.

    Raises
    ------
    RuntimeError
        No view came within a few seconds (another process's question is stuck).
    """
    import json

    import redis

    from jobs.broker import inspect_workers

    ttl = max(float(getattr(settings, "HEALTH_WORKERS_CACHE_S", 10)), 1.0)
    client = redis.Redis.from_url(settings.REDIS_URL, socket_timeout=2, socket_connect_timeout=1)
    try:
        deadline = time.monotonic() + 5
        while True:
            cached = client.get(_WORKER_VIEW_KEY)
            if cached is not None:
                return {**json.loads(cached), "cached": True}
            if client.set(_WORKER_VIEW_LEASE, str(time.time()), nx=True, ex=5):
                try:
                    view = inspect_workers(timeout=1.0, details=True)
                    view["asked_at"] = time.time()
                    client.set(_WORKER_VIEW_KEY, json.dumps(view, default=str), px=int(ttl * 1000))
                finally:
                    client.delete(_WORKER_VIEW_LEASE)
                return view
            if time.monotonic() > deadline:
                raise RuntimeError("no worker view: another process's question did not end")
            time.sleep(0.05)
    finally:
        client.close()


def forget_worker_view() -> None:
    """Drop the cached worker view (after a control command that changes what workers do,
    so the next check asks them again)."""
    import redis

    client = redis.Redis.from_url(settings.REDIS_URL, socket_timeout=2, socket_connect_timeout=1)
    try:
        client.delete(_WORKER_VIEW_KEY)
    finally:
        client.close()


def check_workers() -> dict:
    from jobs.broker import JOB_QUEUES

    replies = worker_view()
    names = replies["names"]
    if not names:
        return {"ok": False, "error": "no Celery worker answered within 1 s", "workers": []}
    consumed = {queue for queues in replies["queues"].values() for queue in queues}
    report = {"workers": names, "queues": {q: q in consumed for q in JOB_QUEUES}}
    missing = [q for q in JOB_QUEUES if q not in consumed]
    if missing and replies["queues"]:  # workers that did not answer the inspect are not counted
        report.update(ok=False, error=f"no worker consumes the queue {', '.join(missing)}")
    return report


def web_processes() -> list[dict]:
    """The web processes that beat in the platform's Redis, every host's: the one reader of
    the web tier's heartbeats (``errp.web_registry``, the lower floor that writes them) in
    the platform; ``jobs.workers`` reads them here. Raises what Redis raises."""
    from errp.web_registry import web_processes as beating

    return beating(settings.REDIS_URL)


def check_web_processes() -> dict:
    """The web processes that beat in Redis (:func:`web_processes`), every host's.

    Informational: the process answering is up whatever the list says (a Django test client
    beats nowhere), so this check fails only when Redis cannot be read.
    """
    found = web_processes()
    return {
        "count": len(found),
        "hosts": sorted({p["host"] for p in found}),
        "processes": [{k: p.get(k) for k in ("host", "pid", "name", "listen")} for p in found],
    }


def check_supervisors() -> dict:
    """What every ``errp serve`` sees of the processes it keeps running
    (``errp.web_registry.supervisor_reports``): degraded while one of them is down and being
    restarted (it keeps dying, or has just died), naming it; the others keep serving.
    Hosts without a supervisor (a test's web process, systemd) report nothing and pass."""
    from errp.web_registry import supervisor_reports

    reports = supervisor_reports(settings.REDIS_URL)
    down = []
    for report in reports:
        for process in report.get("processes", []):
            if process.get("state") != "up":
                down.append({"host": report.get("host"), **process})
    result: dict = {"supervisors": len(reports), "down": down}
    if down:
        result["ok"] = False
        result["error"] = "; ".join(_describe_down(process) for process in down)
    return result


def _describe_down(process: dict) -> str:
    what = f"{process.get('name')} on {process.get('host')}"
    if process.get("state") == "starting":
        return f"{what} is starting again after {process.get('deaths')} death(s) in a row"
    wait = process.get("next_start_in_s")
    return (
        f"{what} is down ({process.get('deaths')} death(s) in a row, last exit code "
        f"{process.get('last_code')}); next start in {wait} s; log {process.get('log')}"
    )


def check_job_roundtrip(*, timeout: float = 5.0) -> dict:
    """Queue the ``ping`` job and wait for a worker's answer.

    Returns
    -------
    dict
        ``ok``, ``ms`` (round-trip wall time in milliseconds), ``worker`` (host name) and,
        on failure, ``error``.
    """
    import json

    import redis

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
        busy = _every_default_worker_busy()
        if busy:
            # Workers that answer the control channel with every pool process at work are a
            # busy platform (the demo lab seeding, a long decoder job), not a broken one: the
            # ping waits its turn in the queue.
            return {"ok": True, "busy": True, "note": busy}
        return {
            "ok": False,
            "error": f"no worker ran the ping job within {timeout:g} s",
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


def _every_default_worker_busy() -> str | None:
    """A note when every worker that consumes the ping's queue is running as many tasks as
    it has pool processes (they answer the control channel, so they are alive); else None."""
    from jobs.broker import DEFAULT_QUEUE

    try:
        replies = worker_view()
    except Exception:  # noqa: BLE001 - cannot tell: not "busy"
        return None
    consumers = [n for n, queues in replies["queues"].items() if DEFAULT_QUEUE in queues]
    if not consumers:
        return None
    for name in consumers:
        size = (replies["stats"].get(name, {}).get("pool", {}) or {}).get("max-concurrency")
        running = len(replies["active"].get(name, []))
        if not size or running < size:
            return None
    return f"every worker of the {DEFAULT_QUEUE} queue is busy ({len(consumers)} answered)"


def check_channel_layer() -> dict:
    from channels.layers import get_channel_layer

    layer = get_channel_layer()
    if layer is None:
        return {"ok": False, "error": "CHANNEL_LAYERS is not configured"}

    async def round_trip() -> bool:
        import asyncio

        channel = await layer.new_channel()
        nonce = secrets.token_hex(8)
        await layer.send(channel, {"type": "health.ping", "nonce": nonce})
        message = await asyncio.wait_for(layer.receive(channel), timeout=2)
        return message.get("nonce") == nonce

    if not async_to_sync(round_trip)():
        return {"ok": False, "error": "the channel layer returned another message"}
    return {"backend": type(layer).__name__}


def runtime() -> dict:
    return {
        "python": sys.version.split()[0],
        "platform_system": platform.system(),
        "platform_module": getattr(platform, "__file__", None),
    }


_roundtrip_lock = threading.Lock()
_roundtrip_last: tuple[float, dict] | None = None


def _cached_roundtrip() -> dict:
    """The job round trip, made at most every ``HEALTH_ROUNDTRIP_CACHE_S`` in this process
    (concurrent callers wait for the one in flight instead of queueing their own ping)."""
    global _roundtrip_last
    with _roundtrip_lock:
        now = time.monotonic()
        if (
            _roundtrip_last is not None
            and now - _roundtrip_last[0] < settings.HEALTH_ROUNDTRIP_CACHE_S
        ):
            return {**_roundtrip_last[1], "cached": True}
        result = _timed(lambda: check_job_roundtrip(timeout=5.0))
        _roundtrip_last = (time.monotonic(), result)
        return result


def platform_health(*, roundtrip: bool = True) -> dict:
    """Status of database (read and write), disk, Redis, workers, channel layer, web
    processes, supervised processes and (optionally) a job round trip.

    Returns
    -------
    dict
        ``{"status": "ok" | "degraded", "checks": {...}, "runtime": {...}}``.
    """

    checks = {
        "database": _timed(check_database),
        "disk": _timed(check_disk),
        "redis": _timed(check_redis),
    }
    down = {"ok": False, "error": "Redis is down", "ms": 0.0}
    if checks["redis"]["ok"]:
        checks["worker"] = _timed(check_workers)
        checks["channel_layer"] = _timed(check_channel_layer)
        checks["web"] = _timed(check_web_processes)
        checks["supervisor"] = _timed(check_supervisors)
    else:
        for name in ("worker", "channel_layer", "web", "supervisor"):
            checks[name] = dict(down)
    if roundtrip:
        if checks["worker"]["ok"]:
            checks["job_roundtrip"] = _cached_roundtrip()
        else:
            checks["job_roundtrip"] = {"ok": False, "error": "no worker is up", "ms": 0.0}
    status = "ok" if all(check["ok"] for check in checks.values()) else "degraded"
    return {"status": status, "checks": checks, "runtime": runtime()}
