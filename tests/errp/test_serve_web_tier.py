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


def _get(url: str, timeout: float = 30) -> int:
    with urllib.request.urlopen(url, timeout=timeout) as reply:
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


def test_a_web_process_that_keeps_dying_is_restarted_with_back_off_while_the_rest_serve(
    tmp_path, settings
):
    """Eight deaths of web-2 in a row (out-of-memory kills, simulated with SIGKILL): the
    supervisor keeps starting it, each time a little later, while web-1 answers every
    request; /healthz's check names web-2 while it is down; it comes back, and only an
    operator's Ctrl-C ends the platform."""
    from core.health import check_supervisors
    from errp.web_registry import supervisor_reports

    web_port, redis_port = free_port(), free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "REDIS_URL")}
    env.update(ERRP_RESTART_BACKOFF_S="0.2", ERRP_RESTART_BACKOFF_MAX_S="3",
               ERRP_RESTART_STABLE_S="3")  # fmt: skip
    serve = start_serve(
        tmp_path, "--no-worker", "--no-demo", "--port", str(web_port),
        "--redis-port", str(redis_port), "--web-workers", "2", env=env,
    )  # fmt: skip
    redis_url = settings.REDIS_URL = f"redis://127.0.0.1:{redis_port}/0"
    try:
        killed: list[int] = []
        deadline = time.monotonic() + 90
        while len(killed) < 8:
            pid = _pid(tmp_path / "web-2.pid")
            if pid and pid not in killed and alive(pid):
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            assert serve.poll() is None, (tmp_path / "serve.out").read_text()
            assert time.monotonic() < deadline, (tmp_path / "serve.out").read_text()
            time.sleep(0.05)
        # The report is written every 2 s: wait for the one after the eighth death.
        while "8 death(s) in a row" not in (report := check_supervisors()).get("error", ""):
            assert time.monotonic() < deadline, (report, (tmp_path / "serve.out").read_text())
            time.sleep(0.2)
        assert report["ok"] is False and [p["name"] for p in report["down"]] == ["web-2"]
        assert "last exit code -9" in report["error"] and "web-2.log" in report["error"]
        # While web-2 is down its socket is closed: every new connection goes to web-1.
        started = time.monotonic()
        statuses = [_get(f"http://127.0.0.1:{web_port}/", timeout=5) for _ in range(20)]
        assert statuses == [200] * 20 and time.monotonic() - started < 10
        # Left alone, it comes back and, once it has run long enough, is forgiven.
        while True:
            states = {
                p["name"]: (p["state"], p["deaths"])
                for r in supervisor_reports(redis_url) for p in r["processes"]
            }  # fmt: skip
            if states.get("web-2") == ("up", 0):
                break
            assert time.monotonic() < deadline + 30, (states, (tmp_path / "serve.out").read_text())
            time.sleep(0.5)
        assert "error" not in check_supervisors()
        out = (tmp_path / "serve.out").read_text()
        assert "web-2 stopped (code -9); starting it again in 0.2 s (1 death in a row)" in out
        assert "(8 deaths in a row)" in out and "starting it again in 3.0 s" in out
        assert "web-1 stopped" not in out
    finally:
        serve.send_signal(signal.SIGINT)
        assert serve.wait(60) == 0, (tmp_path / "serve.out").read_text()
    assert supervisor_reports(redis_url) == [] if _redis_up(redis_url) else True


def _pid(path: Path) -> int:
    """The pid in ``path``, 0 while the supervisor is between two starts."""
    try:
        return int(path.read_text())
    except (FileNotFoundError, ValueError):
        return 0


def _redis_up(url: str) -> bool:
    import redis

    try:
        return bool(redis.Redis.from_url(url, socket_connect_timeout=0.5).ping())
    except redis.RedisError:
        return False
