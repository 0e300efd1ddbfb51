"""Which web processes are serving, on every host: a heartbeat per process in Redis; and
what each host's supervisor (``errp serve``) sees of the processes it keeps running.

Each web process (``errp.web_server``) writes ``errp:web:<host>:<pid>`` every
:data:`BEAT_S` seconds with a time-to-live of :data:`TTL_S`, so a process that dies or loses
its host drops out by itself within ``TTL_S`` seconds. ``errp serve`` waits for a new web
process's first beat (its app is imported and its reactor runs: it can answer), ``/healthz``
and the workers page list the beats. Redis is the one place every web host already shares
(the channel layer, the broker, the rate limits), so the tier needs nothing new to be seen.

Each ``errp serve`` also writes ``errp:supervisor:<host>:<pid>`` (:class:`SupervisorReporter`):
every process it supervises with its state (``up``, ``starting``, ``restarting``), its deaths
in a row and when it is tried next, so ``/healthz`` can say which process keeps dying while
the others serve.

No Django here: the web server's wrapper runs it before Django is set up.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import threading
import time

import redis

logger = logging.getLogger(__name__)

PREFIX = "errp:web:"
BEAT_S = 5.0
"""Seconds between two heartbeats of one web process."""
TTL_S = 15
"""Seconds a heartbeat lives: a process not heard from for this long is not listed."""


def beat_key(host: str, pid: int) -> str:
    return f"{PREFIX}{host}:{pid}"


def _client(redis_url: str) -> redis.Redis:
    return redis.Redis.from_url(redis_url, socket_timeout=1.0, socket_connect_timeout=1.0)


def beat(client: redis.Redis, *, name: str, listen: str, started_at: float) -> None:
    """Write this process's heartbeat once (``listen``: what it serves, e.g. ``fd 5``)."""
    host, pid = socket.gethostname(), os.getpid()
    value = {
        "host": host,
        "pid": pid,
        "name": name,
        "listen": listen,
        "started_at": started_at,
        "beat_at": time.time(),
    }
    client.set(beat_key(host, pid), json.dumps(value), ex=TTL_S)


def start_heartbeat(redis_url: str, *, name: str, listen: str) -> threading.Thread:
    """Beat now and then every :data:`BEAT_S` seconds from a daemon thread (until the
    process ends). A Redis outage is logged and retried: serving never depends on it."""
    client = _client(redis_url)
    started_at = time.time()

    def loop() -> None:
        warned = False
        while True:
            try:
                beat(client, name=name, listen=listen, started_at=started_at)
                warned = False
            except redis.RedisError as error:
                if not warned:
                    logger.warning("web heartbeat: Redis unavailable (%s); retrying", error)
                    warned = True
            time.sleep(BEAT_S)

    thread = threading.Thread(target=loop, name="errp-web-heartbeat", daemon=True)
    thread.start()
    return thread


def web_processes(redis_url: str | None = None, client: redis.Redis | None = None) -> list[dict]:
    """Every web process heard from in the last :data:`TTL_S` seconds, by host then pid.

    Raises
    ------
    redis.RedisError
        When Redis cannot be reached (the caller decides what that means).
    """
    client = client or _client(redis_url or os.environ["REDIS_URL"])
    keys = sorted(client.scan_iter(f"{PREFIX}*", count=500))
    found = []
    for raw in client.mget(keys) if keys else []:
        if raw is None:  # expired between the scan and the read
            continue
        try:
            found.append(json.loads(raw))
        except (ValueError, TypeError):
            continue
    return sorted(found, key=lambda p: (p.get("host", ""), p.get("pid", 0)))


def is_beating(redis_url: str, pid: int, host: str | None = None) -> bool:
    """Whether the web process ``pid`` on ``host`` (this one by default) has beaten."""
    try:
        return bool(_client(redis_url).exists(beat_key(host or socket.gethostname(), pid)))
    except redis.RedisError:
        return False


SUPERVISOR_PREFIX = "errp:supervisor:"


class SupervisorReporter:
    """Writes one supervisor's view of its processes to Redis, every
    ``REPORT_EVERY_S`` seconds, with a time-to-live of :data:`TTL_S` (a supervisor that is
    gone drops out by itself). A Redis outage is logged once and otherwise ignored: the
    supervisor's work never depends on it."""

    def __init__(self, redis_url: str | None, every_s: float = 2.0) -> None:
        self.redis_url, self.every_s = redis_url, every_s
        self.key = f"{SUPERVISOR_PREFIX}{socket.gethostname()}:{os.getpid()}"
        self._last = float("-inf")
        self._warned = False
        self._client = _client(redis_url) if redis_url else None

    def due(self, now: float) -> bool:
        return self._client is not None and now - self._last >= self.every_s

    def write(self, processes: list[dict], now: float) -> None:
        self._last = now
        value = {
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "at": time.time(),
            "processes": processes,
        }
        try:
            self._client.set(self.key, json.dumps(value), ex=TTL_S)
            self._warned = False
        except redis.RedisError as error:
            if not self._warned:
                logger.warning("supervisor report: Redis unavailable (%s); retrying", error)
                self._warned = True

    def clear(self) -> None:
        if self._client is None:
            return
        with contextlib.suppress(redis.RedisError):
            self._client.delete(self.key)


def supervisor_reports(redis_url: str | None = None, client: redis.Redis | None = None) -> list:
    """Every supervisor's latest view (:class:`SupervisorReporter`), by host then pid.

    Raises
    ------
    redis.RedisError
        When Redis cannot be reached.
    """
    client = client or _client(redis_url or os.environ["REDIS_URL"])
    keys = sorted(client.scan_iter(f"{SUPERVISOR_PREFIX}*", count=500))
    found = []
    for raw in client.mget(keys) if keys else []:
        try:
            found.append(json.loads(raw))
        except (ValueError, TypeError):
            continue
    return sorted(found, key=lambda r: (r.get("host", ""), r.get("pid", 0)))
