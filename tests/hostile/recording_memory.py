"""Peak memory of a running web process and of the reader children under it, sampled while a
request runs (for tests/hostile/test_hostile_recording_files.py)."""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from urllib.parse import urlsplit

import psutil


def web_process(base_url: str) -> psutil.Process:
    """The Daphne process (``errp.web_server``) listening on ``base_url``'s port."""
    port = str(urlsplit(base_url).port)
    for process in psutil.process_iter(["cmdline"]):
        cmdline = process.info["cmdline"] or []
        if "errp.web_server" in cmdline and port in cmdline:
            return process
    raise LookupError(f"no errp.web_server process on port {port}")


@dataclass
class Peaks:
    web_mib: float = 0.0
    """Most the web process's resident memory grew over its value at the start."""
    reader_mib: float = 0.0
    """Most a reader child's resident memory grew over the forkserver it came from."""


@contextmanager
def peak_memory(web: psutil.Process, every_s: float = 0.005):
    """Sample ``web`` and its descendants every ``every_s`` seconds; yields :class:`Peaks`,
    filled in when the block ends."""
    peaks = Peaks()
    start = web.memory_info().rss
    done = threading.Event()

    def sample() -> None:
        baseline: dict[int, int] = {}
        while not done.is_set():
            try:
                peaks.web_mib = max(peaks.web_mib, (web.memory_info().rss - start) / 1024**2)
                for child in web.children(recursive=True):
                    try:
                        rss = child.memory_info().rss
                        parent = child.parent()
                        base = baseline.setdefault(
                            parent.pid, parent.memory_info().rss if parent else 0
                        )
                        if parent is not None and parent.pid != web.pid:
                            peaks.reader_mib = max(peaks.reader_mib, (rss - base) / 1024**2)
                    except psutil.Error:
                        continue
            except psutil.Error:
                pass
            time.sleep(every_s)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        yield peaks
    finally:
        done.set()
        sampler.join(5)
