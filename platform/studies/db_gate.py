"""Bounded database concurrency for the participant side, and "busy" answers instead of 500s.

Under ASGI every in-flight request runs its view in a thread of its own and holds a database
connection while it does. A burst of participants (a crowd study going live) would otherwise
open more connections than PostgreSQL allows and make SQLite writers fight for the lock. The
participant pages and API therefore pass through one gate per web process: at most
``settings.STUDIES_DB_CONCURRENCY`` of them work at a time, the rest wait their turn (up to
``STUDIES_DB_WAIT_S``). A database that is still overloaded answers 503 with ``Retry-After``,
which the study page treats like an outage: it keeps the records and sends them again.

**Arrivals do not crowd out the participants already working.** A page load that admits
someone (entry, consent, resume, the study page) costs ten times a batch of records (drawing
the session's plan, rendering HTML), and a study going live brings hundreds at once. Those
views also pass a narrower gate of their own, ``settings.STUDIES_ARRIVAL_CONCURRENCY`` per
web process (default 1), before the shared one: newcomers wait their turn among themselves
(their page load takes longer), while batches from people mid-study keep the other slots
and, with one busy arrival thread at most, the interpreter's time (``bench_study_load.py``:
records p99 during a burst of 500 arrivals).
"""

from __future__ import annotations

import logging
import threading
import time
from functools import wraps

from django.conf import settings
from django.db import InterfaceError, OperationalError

from core.api_edge import unavailable

logger = logging.getLogger(__name__)
_gates: dict[int, threading.BoundedSemaphore] = {}
_arrival_gates: dict[int, threading.BoundedSemaphore] = {}
_lock = threading.Lock()


def participant_gate() -> threading.BoundedSemaphore:
    size = int(settings.STUDIES_DB_CONCURRENCY)
    with _lock:
        if size not in _gates:
            _gates[size] = threading.BoundedSemaphore(size)
        return _gates[size]


def arrival_gate() -> threading.BoundedSemaphore:
    size = int(settings.STUDIES_ARRIVAL_CONCURRENCY)
    with _lock:
        if size not in _arrival_gates:
            _arrival_gates[size] = threading.BoundedSemaphore(size)
        return _arrival_gates[size]


BUSY_RETRY_S = 2
RESENT_FIELDS = ("decision", "token", "code")
"""Form fields a "please retry" page sends again with its button (the signed entry too)."""


def wait_page(request, *, retry_after: int, status: int):
    """The participant page "please retry in N s" (``status`` 429 or 503, ``Retry-After``).

    A GET reloads by itself after ``retry_after`` seconds; a form (consent, resume) is
    offered again as it was sent, behind a "Try again" button, so nobody has to find the
    study link again.
    """
    from django.shortcuts import render

    context = {"retry_after": int(retry_after), "refresh": request.method == "GET"}
    if request.method == "POST":
        context.update(
            form_action=request.path,
            entry=request.POST.get("entry", ""),
            fields=[(name, request.POST[name]) for name in RESENT_FIELDS if name in request.POST],
        )
    response = render(request, "studies/wait.html", context, status=status)
    response["Retry-After"] = str(int(retry_after))
    response["Cache-Control"] = "no-store"
    return response


def _busy(request, json: bool, detail: str):
    if json:
        return unavailable(BUSY_RETRY_S, detail, code="busy")
    return wait_page(request, retry_after=BUSY_RETRY_S, status=503)


def db_gate(*, json: bool, arrival: bool = False):
    """Decorate a participant view: bounded concurrency, 503 on a busy database.

    ``arrival``: the view admits or (re)loads a participant; it passes the arrival gate
    first (see the module's docstring). Both waits together stay within
    ``STUDIES_DB_WAIT_S``.
    """

    def decorate(view):
        @wraps(view)
        def wrapped(request, *args, **kwargs):
            deadline = time.monotonic() + float(settings.STUDIES_DB_WAIT_S)
            lane = arrival_gate() if arrival else None
            if lane is not None and not lane.acquire(timeout=float(settings.STUDIES_DB_WAIT_S)):
                return _busy(request, json, "many people are arriving at once; retry shortly")
            try:
                gate = participant_gate()
                if not gate.acquire(timeout=max(0.0, deadline - time.monotonic())):
                    return _busy(request, json, "too many requests at once; retry shortly")
                try:
                    return view(request, *args, **kwargs)
                except (OperationalError, InterfaceError) as error:
                    logger.warning("database busy in %s: %s", request.path, error)
                    return _busy(request, json, "the database is busy; retry shortly")
                finally:
                    gate.release()
            finally:
                if lane is not None:
                    lane.release()

        wrapped.arrival = arrival  # kept by the decorators above (functools.wraps)
        return wrapped

    return decorate
