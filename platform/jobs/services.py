"""Writes and actions of the jobs app (HackSoft style: keyword-only, one purpose each)."""

from __future__ import annotations

import secrets
import time

from jobs.tasks import ping


def job_roundtrip(*, timeout: float = 5.0) -> dict:
    """Queue the ``ping`` job and wait for a worker's answer.

    Returns
    -------
    dict
        ``ok``, ``ms`` (round-trip wall time in milliseconds), ``worker`` (host name) and,
        on failure, ``error``.
    """
    nonce = secrets.token_hex(8)
    started = time.perf_counter()
    try:
        result = ping.apply_async(args=[nonce]).get(timeout=timeout, propagate=True)
    except Exception as error:  # noqa: BLE001 - reported, not raised: this is a health probe
        return {"ok": False, "error": f"{type(error).__name__}: {error}"}
    elapsed_ms = (time.perf_counter() - started) * 1000
    if result.get("nonce") != nonce:
        return {"ok": False, "error": "the worker answered with another job's nonce"}
    return {
        "ok": True,
        "ms": round(elapsed_ms, 1),
        "worker": result["hostname"],
        "worker_platform_system": result["platform_system"],
    }
