"""Reading an uploaded recording where it cannot take the web server down: in a child
process with a memory limit and a time limit.

The readers are third-party code (MNE, pyxdf, BrainFlow's formats) fed bytes from outside;
a file built to make one allocate gigabytes or loop for minutes must cost one child process,
not the web process every participant and rig talks to. The child is forked from a
forkserver that has the EEG package imported already (a read costs a fork, not an import),
sets ``RLIMIT_AS`` to what it has plus :func:`memory_budget`, reads, and writes the result as
FIF for the parent to load. A child that runs out of memory, crashes or passes the time limit
is a refusal with a reason, never a 500.

Where a process may not have children (a Celery pool process is daemonic), the read runs in
that process: only the demo lab stores files there, and those are ErrP Lab's own.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import multiprocessing as mp
import os
import resource
import threading
from dataclasses import dataclass
from pathlib import Path

logger = logging.getLogger(__name__)

_context_lock = threading.Lock()
_context = None


def memory_budget(file_size: int) -> int:
    """Bytes a read of a ``file_size``-byte file may add: 1.5 GiB plus 8 times the file
    (a recording's samples as float64, a copy, and the filters' working room)."""
    base = int(os.environ.get("ERRP_UPLOAD_READ_BASE_MB", "1536")) * 1024**2
    return base + 8 * file_size


def read_timeout_s() -> float:
    return float(os.environ.get("ERRP_UPLOAD_READ_TIMEOUT_S", "120"))


@dataclass(frozen=True)
class ReadOutcome:
    """What the child said: ``kind`` is ``ok``, ``recording_error`` (``message`` is the
    reader's own text, written for the client), ``memory``, ``timeout``, ``crashed`` (it died
    without a word) or ``error`` (``message`` is for the log only)."""

    kind: str
    message: str = ""


def _forkserver():
    global _context
    with _context_lock:
        if _context is None:
            context = mp.get_context("forkserver")
            context.set_forkserver_preload(["eeg.io", "mne", "numpy"])
            _context = context
        return _context


def _vm_size() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    return 0


def _resolve(reader: str | None):
    if reader is None:
        from eeg.io import read_recording

        return read_recording
    module, _, name = reader.partition(":")
    return getattr(importlib.import_module(module), name)


def _child(path: str, kwargs: dict, out: str, budget: int, reader: str | None, conn) -> None:
    """In the child: limit the address space, read, write FIF, report."""
    try:
        limit = _vm_size() + budget
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    except (OSError, ValueError):  # pragma: no cover - not Linux
        pass
    try:
        from eeg.io import RecordingError

        raw = _resolve(reader)(Path(path), **kwargs)
        raw.save(out, verbose="error", overwrite=True)
        conn.send(ReadOutcome("ok"))
    except RecordingError as error:
        conn.send(ReadOutcome("recording_error", error.problem))
    except MemoryError:
        conn.send(ReadOutcome("memory"))
    except BaseException as error:  # noqa: BLE001 - reported to the parent, which refuses
        with contextlib.suppress(Exception):  # e.g. out of memory while reporting
            conn.send(ReadOutcome("error", repr(error)[:2000]))
    finally:
        conn.close()


def read_to_fif(
    path: Path,
    kwargs: dict,
    out: Path,
    *,
    budget: int | None = None,
    timeout: float | None = None,
    reader: str | None = None,
) -> ReadOutcome:
    """Read the recording ``path`` (``eeg.io.read_recording(path, **kwargs)``, or
    ``reader`` given as ``"module:function"``) into the FIF file ``out``, in a limited child.

    Parameters
    ----------
    budget : int, optional
        Bytes the read may allocate (default :func:`memory_budget` of the file's size).
    timeout : float, optional
        Seconds the read may take (default ``ERRP_UPLOAD_READ_TIMEOUT_S``, 120).
    """
    budget = memory_budget(path.stat().st_size) if budget is None else budget
    timeout = read_timeout_s() if timeout is None else timeout
    if mp.current_process().daemon:
        return _read_here(path, kwargs, out, reader)
    context = _forkserver()
    receive, send = context.Pipe(duplex=False)
    child = context.Process(
        target=_child, args=(str(path), kwargs, str(out), budget, reader, send), daemon=True
    )
    child.start()
    send.close()
    outcome = ReadOutcome("timeout")
    try:
        if receive.poll(timeout):
            try:
                outcome = receive.recv()
            except EOFError:  # the child died before it could report (killed, crashed)
                outcome = ReadOutcome("crashed")
    finally:
        receive.close()
        if outcome.kind == "timeout":
            child.kill()
        child.join(10)
        if child.is_alive():  # pragma: no cover - SIGKILL always ends it
            child.kill()
    if outcome.kind == "ok" and child.exitcode not in (0, None):
        outcome = ReadOutcome("error", f"the reader exited with code {child.exitcode}")
    return outcome


def _read_here(path: Path, kwargs: dict, out: Path, reader: str | None) -> ReadOutcome:
    from eeg.io import RecordingError

    try:
        _resolve(reader)(path, **kwargs).save(out, verbose="error", overwrite=True)
    except RecordingError as error:
        return ReadOutcome("recording_error", error.problem)
    except MemoryError:
        return ReadOutcome("memory")
    except Exception as error:  # noqa: BLE001 - refused by the caller
        return ReadOutcome("error", repr(error)[:2000])
    return ReadOutcome("ok")
