"""``errp serve`` under the faults a supervisor meets: a closed terminal (SIGHUP), a
``kill -9``, and the processes an earlier run left behind. Nothing outlives the supervisor,
and a new run stops what an old one left (saying so) instead of refusing "port in use"."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from errp.processes import free_port, port_is_open, redis_process
from tests.errp.serving import ERRP, alive, start_serve

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _start(tmp_path: Path, web_port: int, redis_port: int) -> subprocess.Popen:
    return start_serve(
        tmp_path, "--no-worker", "--no-demo", "--port", str(web_port),
        "--redis-port", str(redis_port), "--web-workers", "2", timeout=120,
    )  # fmt: skip


def _children(tmp_path: Path) -> dict[str, int]:
    return {p.stem: int(p.read_text()) for p in tmp_path.glob("*.pid") if p.stem != "serve"}


def _wait_gone(pids, ports, timeout=20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not any(alive(p) for p in pids) and not any(port_is_open(p) for p in ports):
            return
        time.sleep(0.2)
    raise AssertionError(f"still alive: {[p for p in pids if alive(p)]}")


def test_a_closed_terminal_stops_every_part(tmp_path):
    web_port, redis_port = free_port(), free_port()
    serve = _start(tmp_path, web_port, redis_port)
    children = _children(tmp_path)
    assert set(children) == {"redis", "web-1", "web-2"}
    serve.send_signal(signal.SIGHUP)
    assert serve.wait(60) == 0, (tmp_path / "serve.out").read_text()
    _wait_gone(children.values(), (web_port, redis_port))
    assert "All ErrP Lab processes stopped." in (tmp_path / "serve.out").read_text()


def test_nothing_outlives_a_killed_supervisor(tmp_path):
    web_port, redis_port = free_port(), free_port()
    serve = _start(tmp_path, web_port, redis_port)
    children = _children(tmp_path)
    serve.kill()  # SIGKILL: no handler runs
    serve.wait(10)
    _wait_gone(children.values(), (web_port, redis_port))


def test_a_new_run_stops_what_an_earlier_one_left_behind(tmp_path):
    web_port, redis_port = free_port(), free_port()
    leftover = redis_process(redis_port, tmp_path).start()  # as a crashed run left it
    try:
        serve = _start(tmp_path, web_port, redis_port)
        printed = (tmp_path / "serve.out").read_text()
        assert f"Stopped redis (pid {leftover.pid}), left running by an earlier" in printed
        assert not leftover.alive()
        serve.send_signal(signal.SIGINT)
        assert serve.wait(60) == 0
    finally:
        leftover.stop()


def test_a_second_serve_on_the_same_folder_is_refused_while_the_first_runs(tmp_path):
    web_port, redis_port = free_port(), free_port()
    first = _start(tmp_path, web_port, redis_port)
    try:
        env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "REDIS_URL")}
        env["ERRP_VAR_DIR"] = str(tmp_path)
        second = subprocess.run(
            [str(ERRP), "serve", "--no-worker", "--no-demo", "--port", str(free_port()),
             "--redis-port", str(free_port())],
            env=env, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert second.returncode == 1
        assert f"another 'errp serve' (pid {first.pid}) is running" in second.stderr + second.stdout
        assert first.poll() is None and port_is_open(web_port)  # the first is untouched
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(60)
