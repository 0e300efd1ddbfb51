"""Bounded database concurrency for the participant side, and "busy" answers instead of 500s.

Under ASGI every in-flight request runs its view in a thread of its own and holds a database
connection while it does. A burst of participants (a crowd study going live) would otherwise
open more connections than PostgreSQL allows and make SQLite writers fight for the lock. The
participant pages and API therefore pass through one gate per web process: at most
``settings.STUDIES_DB_CONCURRENCY`` of them work at a time, the rest wait their turn (up to
``STUDIES_DB_WAIT_S``). A database that is still overloaded answers 503 with ``Retry-After``,
which the study page treats like an outage: it keeps the records and sends them again.

On SQLite every participant request writes (a touch of the session at least), and SQLite has
one writer at a time. Web processes that meet at its lock wait in SQLite's busy handler,
which polls with sleeps of up to 100 ms: at a crowd's pace that, not the work, made the
latency (seconds at 200 participants over two processes). So on SQLite the gate is also one
writer across the processes of this machine: an exclusive ``flock`` on a file beside the
database, which the kernel hands to the next waiter the moment it is released.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import threading
from functools import wraps

from django.conf import settings
from django.db import InterfaceError, OperationalError
from django.http import HttpResponse, JsonResponse

logger = logging.getLogger(__name__)
_gates: dict[int, threading.BoundedSemaphore] = {}
_lock = threading.Lock()


def participant_gate() -> threading.BoundedSemaphore:
    size = int(settings.STUDIES_DB_CONCURRENCY)
    with _lock:
        if size not in _gates:
            _gates[size] = threading.BoundedSemaphore(size)
        return _gates[size]


_writer_lock = threading.Lock()
_writer_files: dict[str, object] = {}


@contextlib.contextmanager
def sqlite_writer_turn():
    """On SQLite: hold the machine-wide writer turn (this process's lock, then the ``flock``
    shared by every process on the database file); elsewhere nothing."""
    from django.db import connection

    if connection.vendor != "sqlite" or str(connection.settings_dict["NAME"]).startswith(
        (":memory:", "file:")
    ):
        yield
        return
    path = f"{connection.settings_dict['NAME']}.writer-turn"
    with _writer_lock:
        handle = _writer_files.get(path)
        if handle is None:
            handle = _writer_files[path] = open(path, "a+b")  # noqa: SIM115 - kept open
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _busy(request, json: bool, detail: str):
    if json:
        response = JsonResponse({"error": "busy", "detail": detail}, status=503)
    else:
        response = HttpResponse(
            "The study server is busy. Please wait a moment and reload this page.",
            status=503,
            content_type="text/plain; charset=utf-8",
        )
    response["Retry-After"] = "2"
    response["Cache-Control"] = "no-store"
    return response


def db_gate(*, json: bool):
    """Decorate a participant view: bounded concurrency, 503 on a busy database."""

    def decorate(view):
        @wraps(view)
        def wrapped(request, *args, **kwargs):
            gate = participant_gate()
            if not gate.acquire(timeout=float(settings.STUDIES_DB_WAIT_S)):
                return _busy(request, json, "too many requests at once; retry shortly")
            try:
                with sqlite_writer_turn():
                    return view(request, *args, **kwargs)
            except (OperationalError, InterfaceError) as error:
                logger.warning("database busy in %s: %s", request.path, error)
                return _busy(request, json, "the database is busy; retry shortly")
            finally:
                gate.release()

        return wrapped

    return decorate
