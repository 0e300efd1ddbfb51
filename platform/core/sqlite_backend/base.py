"""Django's SQLite backend, with writers taking turns through a ``flock`` instead of SQLite's
busy handler.

SQLite has one writer at a time. A transaction that finds the write lock taken waits in
SQLite's busy handler, which polls with sleeps of up to 100 ms: with several web processes
and workers writing (a crowd study on the embedded database), that sleeping, not the work,
made the latency, seconds at 200 participants. Here every transaction (``BEGIN IMMEDIATE``,
the settings' ``transaction_mode``) first takes an exclusive ``flock`` on a file beside the
database, shared by every process on this machine, and gives it back at its commit or
rollback. Waiting for a turn polls every millisecond or so (up to 5 ms), not every 100 ms,
and gives up after the connection's ``timeout`` (20 s) with the error SQLite would give,
"database is locked", which the participant API answers 503 + Retry-After. Statements run
outside a transaction (autocommit) still meet SQLite's own lock, as before.

A database in memory, or one opened by URI, has no file beside it and no turns.
"""

from __future__ import annotations

import fcntl
import threading
import time

from django.db import OperationalError
from django.db.backends.sqlite3 import base

_process_turn = threading.Lock()  # a flock is per open file: threads of a process queue here
_turn_files: dict[str, object] = {}
_turn_files_lock = threading.Lock()


def _turn_file(path: str):
    with _turn_files_lock:
        handle = _turn_files.get(path)
        if handle is None:
            handle = _turn_files[path] = open(path, "a+b")  # noqa: SIM115 - kept open
        return handle


class DatabaseWrapper(base.DatabaseWrapper):
    _holds_turn = False

    def _turn_path(self) -> str | None:
        name = str(self.settings_dict["NAME"])
        if not name or name.startswith((":memory:", "file:")) or "mode=memory" in name:
            return None
        return f"{name}.writer-turn"

    def _take_turn(self) -> None:
        path = self._turn_path()
        if path is None or self._holds_turn:
            return
        handle = _turn_file(path)
        timeout = float(self.settings_dict.get("OPTIONS", {}).get("timeout", 5))
        deadline = time.monotonic() + timeout
        if not _process_turn.acquire(timeout=timeout):
            raise OperationalError("database is locked (no writer turn in this process)")
        try:
            pause = 0.0005
            while True:
                try:
                    fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise OperationalError("database is locked (no writer turn)") from None
                    time.sleep(pause)
                    pause = min(pause * 2, 0.005)
        except BaseException:
            _process_turn.release()
            raise
        self._holds_turn = True

    def _give_turn(self) -> None:
        if not self._holds_turn:
            return
        self._holds_turn = False
        try:
            fcntl.flock(_turn_file(self._turn_path()).fileno(), fcntl.LOCK_UN)
        finally:
            _process_turn.release()

    def _start_transaction_under_autocommit(self) -> None:
        self._take_turn()
        try:
            super()._start_transaction_under_autocommit()
        except BaseException:
            self._give_turn()
            raise

    def _commit(self):
        try:
            return super()._commit()
        finally:
            self._give_turn()

    def _rollback(self):
        try:
            return super()._rollback()
        finally:
            self._give_turn()

    def _close(self):
        try:
            return super()._close()
        finally:
            self._give_turn()
