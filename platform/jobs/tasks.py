"""Celery tasks. Each is a thin adapter: it takes ids or plain JSON values and calls services.

All tasks are JSON-serialised, acknowledged late (settings) and idempotent.
"""

from __future__ import annotations

import platform
import socket
import sys

from celery import shared_task


def runtime_info() -> dict:
    """Where this code runs: host, Python, and proof that stdlib ``platform`` is the real one."""
    return {
        "hostname": socket.gethostname(),
        "python": sys.version.split()[0],
        "platform_system": platform.system(),
        "platform_module": getattr(platform, "__file__", None),
    }


@shared_task(name="jobs.tasks.ping", ignore_result=False, time_limit=30)
def ping(nonce: str) -> dict:
    """The trivial round-trip job: echoes ``nonce`` with the worker's runtime facts.

    Idempotent and side-effect free; ``/healthz`` uses it to prove that the web process,
    Redis and a worker talk to each other.
    """
    return {"nonce": nonce, **runtime_info()}
