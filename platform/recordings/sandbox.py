"""Reading an uploaded recording where nothing else can be read, within a memory and a time
limit.

The readers are third-party code (MNE, pyxdf, BrainFlow's formats) fed bytes from outside;
a file built to make one open a server file (a BrainVision ``DataFile: /etc/passwd``, a FIF
"next part" naming another rig's recording), allocate gigabytes or loop for minutes must
cost one child process and reach nothing. So the read runs in a child forked from a
forkserver that has imported the readers and exercised every format once
(:mod:`recordings.sandbox_preload`: nothing is imported after confinement), and the child,
before it looks at a byte of the upload:

* limits its address space to what it has plus :func:`memory_budget` of the upload's real
  size (the data file, not the header) with a ceiling, and the size of files it may write;
* enters user, mount, network and IPC namespaces of its own with the upload's private
  folder as its root directory and every capability dropped (:func:`jail_to`; best effort:
  where unprivileged user namespaces are off it stays put): nothing outside exists for it,
  not even to ``stat``, and it has no network;
* confines itself with **Landlock** (Linux >= 5.13) to that folder, which holds the
  upload's own files and nothing else: reading them and writing its ``.out/`` is all it may
  do; every other open, create, rename or delete fails, whatever path the file names (TCP
  connect/bind and signals to other processes are denied too where the kernel's Landlock
  ABI has them). What a reader is
  refused is never told apart from what does not exist: the child's messages are ErrP Lab's
  own (:class:`eeg.io.RecordingError` ``problem``), never a reader's exception text;
* reads, validates, computes what the session page shows of the whole recording
  (:func:`recordings.analysis.upload_summary`), writes the normalised FIF into the folder
  and sends back a small summary. The web process never loads the recording.

A kernel without Landlock: uploads are refused (``confinement`` outcome, a 503), unless the
operator sets ``ERRP_UPLOAD_ALLOW_UNCONFINED=1`` to accept the weaker sandbox (limits, no
confinement); either way it is logged at start and shown by :func:`confinement_status`.

Where a process may not have children (a Celery pool process is daemonic), the read runs in
that process: only the demo lab stores files there, and those are ErrP Lab's own.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import importlib
import logging
import multiprocessing as mp
import os
import resource
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

logger = logging.getLogger(__name__)

_context_lock = threading.Lock()
_context = None

OUTPUT_NAME = "normalised_raw.fif"
"""The file the child writes, in the private folder's :data:`OUTPUT_FOLDER`."""
OUTPUT_FOLDER = ".out"
"""The one sub-folder the child may write in (the upload's files are read-only to it; a zip
member's name never starts with a dot)."""


def output_path(folder: Path) -> Path:
    """Where :func:`read_upload` leaves the normalised FIF of ``folder``'s recording."""
    return Path(folder) / OUTPUT_FOLDER / OUTPUT_NAME


COMPRESSED_SUFFIXES = (".gz", ".xdfz")
"""Files whose data size is not their size: their budget is the ceiling."""


def memory_budget(data_bytes: int, *, compressed: bool = False) -> int:
    """Bytes a read may add to the child: ``ERRP_UPLOAD_READ_BASE_MB`` (256) plus 12 times
    the recording's data (samples as float64 from 16-bit integers is 4x, a copy, the
    filters' working room), at most ``ERRP_UPLOAD_READ_MAX_MB`` (3072); a compressed file
    gets the ceiling (its data size is known only once expanded).

    Parameters
    ----------
    data_bytes : int
        The size of the files holding the samples (a BrainVision ``.eeg``, not its ``.vhdr``).
    """
    base = int(os.environ.get("ERRP_UPLOAD_READ_BASE_MB", "256")) * 1024**2
    ceiling = int(os.environ.get("ERRP_UPLOAD_READ_MAX_MB", "3072")) * 1024**2
    if compressed:
        return ceiling
    return min(base + 12 * int(data_bytes), ceiling)


def read_timeout_s() -> float:
    return float(os.environ.get("ERRP_UPLOAD_READ_TIMEOUT_S", "120"))


def unconfined_reads_allowed() -> bool:
    """``ERRP_UPLOAD_ALLOW_UNCONFINED=1``: read uploads without Landlock where the kernel has
    none (the limits still apply; the reader could open any file the server can)."""
    return os.environ.get("ERRP_UPLOAD_ALLOW_UNCONFINED", "").strip().lower() in (
        "1",
        "true",
        "yes",
    )


@dataclass(frozen=True)
class ReadOutcome:
    """What the child said.

    ``kind`` is ``ok`` (``summary`` holds what :func:`recordings.analysis.upload_summary`
    found), ``recording_error`` (``message`` is an :class:`eeg.io.RecordingError`'s problem,
    ErrP Lab's words, and ``part`` the file of the upload it names), ``memory``, ``timeout``,
    ``crashed`` (it died without a word), ``confinement`` (this kernel cannot confine the
    reader and the operator has not allowed reading without) or ``error`` (``message`` is for
    the log only: a third-party reader's text).
    """

    kind: str
    message: str = ""
    part: str = ""
    summary: dict = field(default_factory=dict)
    detail: str = ""
    """What a third-party reader said behind a ``recording_error`` (for the log only)."""
    peak_bytes: int = 0
    """How much the reader child's resident memory grew at its peak, over what it shared
    with the forkserver when it started (0 where it could not say: killed, crashed)."""


# ------------------------------------------------------------------------------ Landlock
_SYS_CREATE_RULESET, _SYS_ADD_RULE, _SYS_RESTRICT_SELF = 444, 445, 446  # every Linux arch
_CREATE_RULESET_VERSION = 1
_RULE_PATH_BENEATH = 1
_PR_SET_NO_NEW_PRIVS = 38

_FS_EXECUTE, _FS_WRITE_FILE, _FS_READ_FILE, _FS_READ_DIR = 1 << 0, 1 << 1, 1 << 2, 1 << 3
_FS_REMOVE_FILE, _FS_MAKE_REG, _FS_TRUNCATE = 1 << 5, 1 << 8, 1 << 14
_FS_BY_ABI = {1: (1 << 13) - 1, 2: (1 << 14) - 1, 3: (1 << 15) - 1, 5: (1 << 16) - 1}
"""Every filesystem right the ABI knows (refer came in 2, truncate in 3, ioctl_dev in 5)."""
_NET_BIND_TCP, _NET_CONNECT_TCP = 1 << 0, 1 << 1
_SCOPE_ABSTRACT_UNIX_SOCKET, _SCOPE_SIGNAL = 1 << 0, 1 << 1


class _RulesetAttr(ctypes.Structure):
    _fields_ = [
        ("handled_access_fs", ctypes.c_uint64),
        ("handled_access_net", ctypes.c_uint64),
        ("scoped", ctypes.c_uint64),
    ]


class _PathBeneathAttr(ctypes.Structure):
    _pack_ = 1
    _fields_ = [("allowed_access", ctypes.c_uint64), ("parent_fd", ctypes.c_int32)]


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def landlock_abi() -> int:
    """The kernel's Landlock ABI version (0: none, or not Linux)."""
    try:
        version = _libc().syscall(_SYS_CREATE_RULESET, None, ctypes.c_size_t(0),
                                  ctypes.c_uint32(_CREATE_RULESET_VERSION))  # fmt: skip
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return 0
    return max(int(version), 0)


class ConfinementError(OSError):
    """Landlock could not be applied."""


def confine_to(folder: Path, writable: Path | None = None) -> int:
    """Allow this process (and any it starts) file access under ``folder`` only, for good.

    Reading files under ``folder`` stays allowed, and writing, creating, truncating and
    removing regular files under ``writable`` (a folder inside it); everything else on every
    path (execute, other folders, devices, making links) is refused by the kernel. Where the
    ABI has them, TCP bind/connect and signals or abstract sockets to processes outside are
    refused too.

    Returns
    -------
    abi : int
        The Landlock ABI used.

    Raises
    ------
    ConfinementError
        The kernel has no Landlock, or a step failed.
    """
    abi = landlock_abi()
    if abi < 1:
        raise ConfinementError("this kernel has no Landlock")
    libc = _libc()
    handled_fs = _FS_BY_ABI[max(k for k in _FS_BY_ABI if k <= abi)]
    attr = _RulesetAttr(
        handled_access_fs=handled_fs,
        handled_access_net=(_NET_BIND_TCP | _NET_CONNECT_TCP) if abi >= 4 else 0,
        scoped=(_SCOPE_ABSTRACT_UNIX_SOCKET | _SCOPE_SIGNAL) if abi >= 6 else 0,
    )
    size = 8 if abi < 4 else 16 if abi < 6 else 24
    ruleset = libc.syscall(_SYS_CREATE_RULESET, ctypes.byref(attr), ctypes.c_size_t(size),
                           ctypes.c_uint32(0))  # fmt: skip
    if ruleset < 0:
        raise ConfinementError(f"landlock_create_ruleset: errno {ctypes.get_errno()}")
    try:
        read = _FS_READ_FILE | _FS_READ_DIR
        write = read | _FS_WRITE_FILE | _FS_MAKE_REG | _FS_REMOVE_FILE
        if abi >= 3:
            write |= _FS_TRUNCATE
        rules = [(folder, read)] + ([(writable, write)] if writable is not None else [])
        for where, allowed in rules:
            where_fd = os.open(where, os.O_PATH | os.O_DIRECTORY | os.O_CLOEXEC)
            try:
                rule = _PathBeneathAttr(allowed_access=allowed, parent_fd=where_fd)
                if libc.syscall(_SYS_ADD_RULE, ctypes.c_int(ruleset),
                                ctypes.c_int(_RULE_PATH_BENEATH), ctypes.byref(rule),
                                ctypes.c_uint32(0)) < 0:  # fmt: skip
                    raise ConfinementError(f"landlock_add_rule: errno {ctypes.get_errno()}")
            finally:
                os.close(where_fd)
        if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
            raise ConfinementError(f"prctl(NO_NEW_PRIVS): errno {ctypes.get_errno()}")
        if libc.syscall(_SYS_RESTRICT_SELF, ctypes.c_int(ruleset), ctypes.c_uint32(0)) < 0:
            raise ConfinementError(f"landlock_restrict_self: errno {ctypes.get_errno()}")
    finally:
        os.close(ruleset)
    return abi


_CLONE_NEWUSER, _CLONE_NEWNS, _CLONE_NEWNET, _CLONE_NEWIPC = (
    0x10000000,
    0x00020000,
    0x40000000,
    0x08000000,
)
_CAP_VERSION_3 = 0x20080522


class _CapHeader(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]


class _CapData(ctypes.Structure):
    _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                ("inheritable", ctypes.c_uint32)]  # fmt: skip


def user_namespaces_available() -> bool:
    """Whether this kernel lets an unprivileged process make a user namespace (what
    :func:`jail_to` needs), tried in a throw-away child."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child's exit code is the answer
        os._exit(0 if _libc().unshare(ctypes.c_int(_CLONE_NEWUSER)) == 0 else 1)
    return os.waitpid(pid, 0)[1] == 0


def jail_to(folder: Path) -> bool:
    """Make ``folder`` this process's root directory, in user, mount, network and IPC
    namespaces of its own, then drop every capability (so it cannot chroot again to climb
    out): paths outside then do not exist for it at all, not even to ``stat`` (which Landlock
    does not govern), and it has no network (no UDP, no socket files) at all.

    Best effort, on top of :func:`confine_to`: where unprivileged user namespaces are off,
    returns False and the process stays where it was (Landlock still confines it).
    """
    libc = _libc()
    if (
        libc.unshare(ctypes.c_int(_CLONE_NEWUSER | _CLONE_NEWNS | _CLONE_NEWNET | _CLONE_NEWIPC))
        != 0
    ):
        return False
    try:
        os.chroot(folder)
        os.chdir("/")
    except OSError:
        return False
    header = _CapHeader(version=_CAP_VERSION_3, pid=0)
    data = (_CapData * 2)()
    if libc.capset(ctypes.byref(header), data) != 0:
        raise ConfinementError(f"capset: errno {ctypes.get_errno()}")
    return True


_status_logged = False


def confinement_status() -> dict:
    """How uploads are read on this machine (for ``/healthz`` details and the log):
    ``{"mode": "landlock" | "unconfined (allowed by ERRP_UPLOAD_ALLOW_UNCONFINED)" |
    "refused", "landlock_abi": n, "detail": text}``."""
    global _status_logged
    abi = landlock_abi()
    if abi >= 1:
        status = {"mode": "landlock", "landlock_abi": abi,
                  "detail": "uploads are read confined to their own folder"}  # fmt: skip
    elif unconfined_reads_allowed():
        status = {"mode": "unconfined (allowed by ERRP_UPLOAD_ALLOW_UNCONFINED)",
                  "landlock_abi": 0,
                  "detail": "this kernel has no Landlock: upload readers are limited in memory "
                            "and time but could open any file the server can"}  # fmt: skip
    else:
        status = {"mode": "refused", "landlock_abi": 0,
                  "detail": "this kernel has no Landlock: uploads are refused (set "
                            "ERRP_UPLOAD_ALLOW_UNCONFINED=1 to read them unconfined)"}  # fmt: skip
    if not _status_logged:
        _status_logged = True
        log = logger.info if status["mode"] == "landlock" else logger.error
        log("upload readers: %s (%s)", status["mode"], status["detail"])
    return status


# --------------------------------------------------------------------------- the child
def _forkserver():
    """The forkserver context, its server started with :mod:`recordings.sandbox_preload`
    imported (Python 3.11's forkserver ignores the parent's ``sys.path`` for its preload, so
    the folder of the Django apps goes to it through ``PYTHONPATH``)."""
    global _context
    with _context_lock:
        if _context is None:
            from multiprocessing import forkserver

            context = mp.get_context("forkserver")
            context.set_forkserver_preload(["recordings.sandbox_preload"])
            # kept in this process's environment: a forkserver that died is started again
            # by the next read, and it must find the apps too
            apps = str(Path(__file__).resolve().parents[1])
            before = os.environ.get("PYTHONPATH", "")
            if apps not in before.split(os.pathsep):
                os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (apps, before) if p)
            forkserver.ensure_running()
            _context = context
        return _context


def _vm_size() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    return 0


def _rss_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def _resolve(reader: str | None):
    if reader is None:
        from eeg.io import read_recording

        return read_recording
    module, _, name = reader.partition(":")
    return getattr(importlib.import_module(module), name)


def _limit(budget: int, write_limit: int) -> None:
    try:
        limit = _vm_size() + budget
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        resource.setrlimit(resource.RLIMIT_FSIZE, (write_limit, write_limit))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (OSError, ValueError):  # pragma: no cover - not Linux
        pass


def _read_and_summarise(read, folder: Path, name: str, kwargs: dict) -> ReadOutcome:
    """Read ``folder/name``, summarise, write the FIF; what the child (or a daemon) runs."""
    from eeg.io import RecordingError
    from recordings.analysis import upload_summary

    try:
        raw = read(folder / name, **kwargs)
        if not hasattr(raw, "save"):  # a hostile reader's return value, or a broken one
            return ReadOutcome("error", f"the reader returned {type(raw).__name__}")
        summary = upload_summary(raw)
        raw.save(output_path(folder), verbose="error", overwrite=True)
        return ReadOutcome("ok", summary=summary)
    except RecordingError as error:
        problem = error.problem
        if str(folder) != os.sep:  # not jailed: the folder's path is the server's
            problem = problem.replace(str(folder) + os.sep, "").replace(str(folder), "")
        return ReadOutcome("recording_error", problem, part=Path(error.path).name,
                           detail=error.detail[:2000])  # fmt: skip
    except MemoryError:
        return ReadOutcome("memory")


def _child(folder: str, name: str, kwargs: dict, budget: int, write_limit: int,
           reader: str | None, confine: bool, conn) -> None:  # fmt: skip
    """In the child: limit, confine, read, summarise, write FIF, report."""
    try:
        _limit(budget, write_limit)
        read = _resolve(reader)  # imported before confinement: a test reader is a module
        # a no-op where the forkserver preloaded it; else this child warms up itself (slower,
        # still correct: nothing may need importing once confined)
        importlib.import_module("recordings.sandbox_preload")
        start = _rss_bytes()  # /proc is out of reach once confined
        os.chdir(folder)
        here = Path(folder)
        if confine:
            try:
                if jail_to(here):  # the folder is "/" from now on
                    kwargs = {k: _in_jail(v, here) for k, v in kwargs.items()}
                    here = Path("/")
                confine_to(here, here / OUTPUT_FOLDER)
            except ConfinementError as error:
                conn.send(ReadOutcome("confinement", str(error)))
                return
        writable = str(here / OUTPUT_FOLDER)
        # temporary files and MNE's configuration (none there) only in the writable folder
        os.environ["TMPDIR"] = os.environ["_MNE_FAKE_HOME_DIR"] = writable
        import tempfile

        tempfile.tempdir = writable
        outcome = _read_and_summarise(read, here, name, kwargs)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - start
        conn.send(dataclasses.replace(outcome, peak_bytes=max(peak, 0)))
    except MemoryError:
        with contextlib.suppress(Exception):
            conn.send(ReadOutcome("memory"))
    except BaseException as error:  # noqa: BLE001 - reported to the parent, which refuses
        with contextlib.suppress(Exception):  # e.g. out of memory while reporting
            import traceback

            where = "".join(traceback.format_tb(error.__traceback__)[-12:])
            conn.send(ReadOutcome("error", f"{error!r}\n{where}"[-6000:]))
    finally:
        conn.close()


def _in_jail(value, folder: Path):
    """A keyword argument naming a file of ``folder`` (the marker table), as the jailed
    child sees it (relative to its new root)."""
    if isinstance(value, str) and value.startswith(str(folder) + os.sep):
        return "/" + os.path.relpath(value, folder)
    return value


def data_bytes(folder: Path) -> int:
    """The size of the files in ``folder`` (an upload's members: its data file dominates)."""
    return sum(p.stat().st_size for p in folder.iterdir() if p.is_file())


def read_upload(
    folder: Path,
    name: str,
    kwargs: dict,
    *,
    budget: int | None = None,
    timeout: float | None = None,
    reader: str | None = None,
) -> ReadOutcome:
    """Read the recording ``folder/name`` (``eeg.io.read_recording``, or ``reader`` given as
    ``"module:function"``) in a confined, limited child; on success the normalised FIF is
    ``folder/`` :data:`OUTPUT_NAME` and the outcome's ``summary`` what the page shows.

    Parameters
    ----------
    folder : Path
        A private folder holding the upload's own files and nothing else (the child can
        read and write there and nowhere else).
    name : str
        The main file, in ``folder``.
    budget : int, optional
        Bytes the read may allocate (default :func:`memory_budget` of the folder's data).
    timeout : float, optional
        Seconds the read may take (default ``ERRP_UPLOAD_READ_TIMEOUT_S``, 120).
    """
    folder = Path(folder)
    size = data_bytes(folder)
    (folder / OUTPUT_FOLDER).mkdir(mode=0o700, exist_ok=True)
    if budget is None:
        budget = memory_budget(size, compressed=name.lower().endswith(COMPRESSED_SUFFIXES))
    timeout = read_timeout_s() if timeout is None else timeout
    if mp.current_process().daemon:
        return _read_here(folder, name, kwargs, reader)
    confine = confinement_status()["mode"] == "landlock"
    if not confine and not unconfined_reads_allowed():
        return ReadOutcome("confinement", "this kernel has no Landlock")
    # The FIF written may be float32 of 16-bit samples (2x), plus headroom; a compressed
    # upload may expand to the memory ceiling.
    write_limit = 64 * 1024**2 + 4 * (
        budget if name.lower().endswith(COMPRESSED_SUFFIXES) else size
    )
    context = _forkserver()
    for attempt in range(3):
        receive, send = context.Pipe(duplex=False)
        child = context.Process(
            target=_child,
            args=(str(folder), name, kwargs, budget, write_limit, reader, confine, send),
            daemon=True,
        )
        try:
            child.start()
            break
        except (EOFError, OSError) as error:
            # the forkserver died (the OOM killer, an operator): multiprocessing starts a new
            # one once it sees the old one gone
            receive.close()
            send.close()
            logger.warning("upload reader forkserver gone (%r); starting another", error)
            if attempt == 2:
                return ReadOutcome("crashed")
            time.sleep(0.2 * (attempt + 1))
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


def _read_here(folder: Path, name: str, kwargs: dict, reader: str | None) -> ReadOutcome:
    try:
        return _read_and_summarise(_resolve(reader), folder, name, kwargs)
    except Exception as error:  # noqa: BLE001 - refused by the caller
        return ReadOutcome("error", repr(error)[:2000])
