"""The rig's HTTP to the platform: one way to open a connection, for uploads
(:mod:`rig.upload`) and model downloads (:mod:`rig.model_source`).

Plain :mod:`http.client` (no third-party client on a lab machine), streaming bodies both
ways so a large recording or model never sits whole in memory.
"""

from __future__ import annotations

import http.client
from urllib.parse import SplitResult


def open_connection(url: SplitResult, *, timeout: float) -> http.client.HTTPConnection:
    """An HTTP or HTTPS connection to ``url``'s host and port (not yet connected)."""
    cls = http.client.HTTPSConnection if url.scheme == "https" else http.client.HTTPConnection
    return cls(url.hostname, url.port, timeout=timeout)
