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
    with connection.cursor() as cursor:
        cursor.execute("SELECT 1")
        cursor.fetchone()
    return {"vendor": connection.vendor, "name": str(settings.DATABASES["default"]["NAME"])}


def check_redis() -> dict:
    import redis

    client = redis.Redis.from_url(settings.REDIS_URL, socket_timeout=1, socket_connect_timeout=1)
    info = client.info("server")
    return {"version": info.get("redis_version"), "port": info.get("tcp_port")}


def check_workers() -> dict:
    from jobs.broker import JOB_QUEUES, inspect_workers

    replies = inspect_workers(timeout=1.0, details=False)
    names = replies["names"]
    if not names:
        return {"ok": False, "error": "no Celery worker answered within 1 s", "workers": []}
    consumed = {queue for queues in replies["queues"].values() for queue in queues}
    report = {"workers": names, "queues": {q: q in consumed for q in JOB_QUEUES}}
    missing = [q for q in JOB_QUEUES if q not in consumed]
    if missing and replies["queues"]:  # workers that did not answer the inspect are not counted
        report.update(ok=False, error=f"no worker consumes the queue {', '.join(missing)}")
    return report


def check_web_processes() -> dict:
    """The web processes that beat in Redis (``errp.web_registry``), every host's.

    Informational: the process answering is up whatever the list says (a Django test client
    beats nowhere), so this check fails only when Redis cannot be read.
    """
    from errp.web_registry import web_processes

    found = web_processes(settings.REDIS_URL)
    return {
        "count": len(found),
        "hosts": sorted({p["host"] for p in found}),
        "processes": [{k: p.get(k) for k in ("host", "pid", "name", "listen")} for p in found],
    }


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
    from jobs.broker import DEFAULT_QUEUE, inspect_workers

    try:
        replies = inspect_workers(timeout=1.0)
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
    """Status of database, Redis, workers, channel layer and (optionally) a job round trip.

    Returns
    -------
    dict
        ``{"status": "ok" | "degraded", "checks": {...}, "runtime": {...}}``.
    """

    checks = {"database": _timed(check_database), "redis": _timed(check_redis)}
    down = {"ok": False, "error": "Redis is down", "ms": 0.0}
    if checks["redis"]["ok"]:
        checks["worker"] = _timed(check_workers)
        checks["channel_layer"] = _timed(check_channel_layer)
        checks["web"] = _timed(check_web_processes)
    else:
        checks["worker"] = dict(down)
        checks["channel_layer"] = dict(down)
        checks["web"] = dict(down)
    if roundtrip:
        if checks["worker"]["ok"]:
            checks["job_roundtrip"] = _cached_roundtrip()
        else:
            checks["job_roundtrip"] = {"ok": False, "error": "no worker is up", "ms": 0.0}
    status = "ok" if all(check["ok"] for check in checks.values()) else "degraded"
    return {"status": status, "checks": checks, "runtime": runtime()}
