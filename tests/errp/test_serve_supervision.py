"""``errp serve``'s supervision, process by process: a process that dies is started again
after a back-off that doubles with each death in a row up to a cap, and forgiven once it has
run long enough; nothing it supervises ends the platform (real child processes)."""

from __future__ import annotations

import sys
import time

import pytest

from errp import serve
from errp.processes import ManagedProcess
from errp.serve import Supervised, supervise_once


@pytest.fixture
def quick_backoff(monkeypatch):
    monkeypatch.setattr(serve, "RESTART_BACKOFF_S", 0.1)
    monkeypatch.setattr(serve, "RESTART_BACKOFF_MAX_S", 0.4)
    monkeypatch.setattr(serve, "RESTART_STABLE_S", 0.6)


def _process(tmp_path, code: str) -> ManagedProcess:
    return ManagedProcess("worker-x", [sys.executable, "-c", code], tmp_path)


def _run_until(entry: Supervised, predicate, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        supervise_once([entry], time.monotonic())
        assert time.monotonic() < deadline, entry
        time.sleep(0.02)


def test_a_process_that_keeps_dying_is_restarted_later_each_time(tmp_path, quick_backoff):
    entry = Supervised(_process(tmp_path, "raise SystemExit(3)").launch())
    delays = []
    for deaths in range(1, 6):
        _run_until(entry, lambda d=deaths: entry.deaths == d)
        assert entry.last_code == 3 and entry.state(None) == "restarting"
        delays.append(round(entry.next_start - time.monotonic(), 1))
        _run_until(entry, lambda: entry.next_start is None)  # started again
    assert delays == [0.1, 0.2, 0.4, 0.4, 0.4]  # doubling, capped
    entry.process.stop()


def test_a_process_that_runs_long_enough_is_forgiven(tmp_path, quick_backoff):
    entry = Supervised(_process(tmp_path, "raise SystemExit(1)").launch())
    _run_until(entry, lambda: entry.deaths == 2)
    entry.process.argv = [sys.executable, "-c", "import time; time.sleep(30)"]  # it recovers
    _run_until(entry, lambda: entry.next_start is None and entry.process.alive())
    assert entry.state(None) == "up" and entry.deaths == 2
    _run_until(entry, lambda: entry.deaths == 0, timeout=5)
    report = entry.report(None, time.monotonic())
    assert report["state"] == "up" and report["deaths"] == 0 and report["last_code"] == 1
    entry.process.stop()


def test_a_web_process_in_a_crash_loop_gives_its_socket_back(tmp_path, quick_backoff):
    released, renewed = [], []

    def renew() -> ManagedProcess:
        renewed.append(time.monotonic())
        return _process(tmp_path, "raise SystemExit(9)")

    entry = Supervised(
        _process(tmp_path, "raise SystemExit(9)").launch(),
        release=lambda: released.append(time.monotonic()),
        renew=renew,
    )
    _run_until(entry, lambda: entry.deaths == 1)
    assert released == []  # a one-off death keeps the socket: its connections wait there
    _run_until(entry, lambda: entry.deaths == 2)
    assert len(released) == 1 and entry.released
    _run_until(entry, lambda: entry.deaths == 3)
    assert len(renewed) == 1 and len(released) == 2  # a new socket, released again
    entry.process.stop()
