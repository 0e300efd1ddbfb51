"""``errp serve --web-workers N``: N web processes share the port, every one of them answers,
every one is seen in Redis, and one that dies is started again while the port keeps answering.
"""

from __future__ import annotations

import os
import signal
import time
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from errp.processes import free_port
from errp.web_registry import web_processes
from tests.errp.serving import alive, start_serve

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _get(url: str) -> int:
    with urllib.request.urlopen(url, timeout=30) as reply:
        reply.read()
        return reply.status


def _access_lines(log: Path) -> int:
    return sum('"GET /"' in line for line in log.read_text(errors="replace").splitlines())


@pytest.fixture
def served(tmp_path):
    web_port, redis_port = free_port(), free_port()
    serve = start_serve(
        tmp_path, "--no-worker", "--no-demo", "--port", str(web_port),
        "--redis-port", str(redis_port), "--web-workers", "3",
    )  # fmt: skip
    yield serve, tmp_path, web_port, f"redis://127.0.0.1:{redis_port}/0"
    serve.send_signal(signal.SIGINT)
    assert serve.wait(60) == 0, (tmp_path / "serve.out").read_text()


def test_every_web_process_beats_and_answers_on_the_one_port(served):
    serve, run_dir, port, redis_url = served
    pids = {int((run_dir / f"web-{n}.pid").read_text()) for n in (1, 2, 3)}
    beating = web_processes(redis_url)
    assert {p["pid"] for p in beating} == pids
    assert {p["name"] for p in beating} == {"web-1", "web-2", "web-3"}

    # New connections are spread by the kernel (SO_REUSEPORT): 90 of them reach all three.
    with ThreadPoolExecutor(6) as pool:
        statuses = list(pool.map(_get, [f"http://127.0.0.1:{port}/"] * 90))
    assert statuses == [200] * 90
    served_by = {n: _access_lines(run_dir / f"web-{n}.log") for n in (1, 2, 3)}
    assert all(count > 0 for count in served_by.values()), served_by
    assert sum(served_by.values()) >= 90


def test_a_killed_web_process_is_started_again_and_the_port_keeps_answering(served):
    serve, run_dir, port, redis_url = served
    old = int((run_dir / "web-2.pid").read_text())
    os.kill(old, signal.SIGKILL)
    # While web-2 is down its socket queues connections; the others answer theirs.
    with ThreadPoolExecutor(4) as pool:
        statuses = list(pool.map(_get, [f"http://127.0.0.1:{port}/"] * 24))
    assert statuses == [200] * 24
    deadline = time.monotonic() + 60
    while True:
        new = int((run_dir / "web-2.pid").read_text())
        if new != old and new in {p["pid"] for p in web_processes(redis_url)}:
            break
        assert time.monotonic() < deadline, (run_dir / "serve.out").read_text()
        time.sleep(0.3)
    assert alive(new) and not alive(old)
    assert serve.poll() is None  # the supervisor carried on
    assert "web-2 stopped (code -9); starting it again" in (run_dir / "serve.out").read_text()
