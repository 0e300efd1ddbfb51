"""``errp serve`` (behind ``make run``) starts every part, serves a green health page, and
leaves nothing behind on Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from errp.processes import free_port, port_is_open

ERRP = Path(sys.executable).parent / "errp"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); read its state.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.integration
def test_serve_runs_the_platform_and_stops_cleanly_on_ctrl_c(tmp_path):
    web_port, redis_port = free_port(), free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "REDIS_URL")}
    env["ERRP_VAR_DIR"] = str(tmp_path)
    output = open(tmp_path / "serve.out", "w+")  # noqa: SIM115
    serve = subprocess.Popen(
        [
            str(ERRP),
            "serve",
            "--port",
            str(web_port),
            "--redis-port",
            str(redis_port),
            "--web-workers",
            "2",
        ],
        env=env,
        stdout=output,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 150
        while "Press Ctrl-C" not in (tmp_path / "serve.out").read_text():
            assert serve.poll() is None, (tmp_path / "serve.out").read_text()
            assert time.monotonic() < deadline, "errp serve did not come up in time"
            time.sleep(0.5)
        printed = (tmp_path / "serve.out").read_text()
        assert f"http://127.0.0.1:{web_port}/" in printed
        assert "staff login     staff / " in printed
        assert "demo lab      seeding simulated sessions in job 1" in printed

        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/healthz", timeout=30) as reply:
            report = json.load(reply)
        assert report == {"status": "ok"}, report  # anonymous: the status only
        assert port_is_open(redis_port)  # its private Redis
        assert (tmp_path / "errp.sqlite3").exists()  # and SQLite by default

        pids = {p.stem: int(p.read_text()) for p in tmp_path.glob("*.pid")}
        assert pids.pop("serve") == serve.pid  # the supervisor records itself
        # A worker per queue, and the web processes asked for.
        assert set(pids) == {"redis", "worker", "worker-rl", "web-1", "web-2"}
        assert all(_pid_alive(pid) for pid in pids.values())
    finally:
        serve.send_signal(signal.SIGINT)
        code = serve.wait(60)
        output.close()
    assert code == 0, (tmp_path / "serve.out").read_text()
    assert "All ErrP Lab processes stopped." in (tmp_path / "serve.out").read_text()
    assert not any(_pid_alive(pid) for pid in pids.values())
    assert not list(tmp_path.glob("*.pid"))
    assert not port_is_open(web_port) and not port_is_open(redis_port)


def test_serve_refuses_a_port_in_use_and_says_which(tmp_path):
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        env = dict(os.environ, ERRP_VAR_DIR=str(tmp_path))
        result = subprocess.run(
            [str(ERRP), "serve", "--port", str(port), "--redis-port", str(free_port())],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert result.returncode == 1
    assert f"port {port} (for the web server) is already in use" in result.stderr
