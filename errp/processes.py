"""Start, watch and stop the platform's real processes: Redis, Celery workers, Daphne.

Used by ``errp serve`` (behind ``make run``) and by the integration-test fixtures, so the
processes a test talks to are started exactly as a user's are. Every process runs in its own
process group, its pid is written to a file, and :meth:`ManagedProcess.stop` ends the whole
group by pid (SIGTERM, then SIGKILL after a grace period) so nothing is left behind.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from errp.paths import PLATFORM_DIR, REPO_ROOT

logger = logging.getLogger(__name__)


class ProcessError(RuntimeError):
    """A managed process failed to start, died, or did not become ready in time."""


XDIST_PORTS = 3000
"""Under pytest-xdist, worker ``gwN`` hands out ports from ``ERRP_TEST_PORT_BASE + 3000 N``
on (base 20000; ``make test`` gives the PostgreSQL run beside it another), 3000 of them, below
the kernel's ephemeral range: two test processes never pick the same free port for processes
they start later."""
_next_port: list[int] = []


def free_port(host: str = "127.0.0.1") -> int:
    """Return a TCP port on ``host`` that nothing listens on right now."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    first = int(os.environ.get("ERRP_TEST_PORT_BASE", "20000"))
    if worker.startswith("gw") and worker[2:].isdigit():
        first += XDIST_PORTS * int(worker[2:])
    if worker and first + XDIST_PORTS <= 32768:
        if not _next_port:  # a random start: a child process of this worker picks elsewhere
            _next_port.append(int.from_bytes(os.urandom(2), "big") % XDIST_PORTS)
        for _ in range(XDIST_PORTS):
            port = first + _next_port[0] % XDIST_PORTS
            _next_port[0] += 1
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
                try:
                    sock.bind((host, port))
                except OSError:
                    continue
                return port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


def port_is_open(port: int, host: str = "127.0.0.1", timeout: float = 0.2) -> bool:
    """True when something accepts TCP connections on ``host:port``."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def platform_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment every platform process gets: ``platform/`` and the repo on the path."""
    env = dict(os.environ)
    paths = [str(PLATFORM_DIR), str(REPO_ROOT)]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    env.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")
    env["PYTHONUNBUFFERED"] = "1"
    if extra:
        env.update(extra)
    return env


@dataclass
class ManagedProcess:
    """One supervised child process with a pid file and a log file.

    Attributes
    ----------
    name : str
        Short name used in messages and file names (``redis``, ``worker``, ``web``).
    argv : sequence of str
        The command line.
    run_dir : Path
        Folder for ``<name>.pid`` and ``<name>.log``.
    env : dict or None
        Environment of the child; the parent's when None.
    cwd : Path or None
        Working directory of the child.
    ready : callable or None
        ``ready() -> bool``; :meth:`start` waits until it returns True.
    pass_fds : tuple of int
        File descriptors the child inherits (a listening socket made by the supervisor).
    """

    name: str
    argv: Sequence[str]
    run_dir: Path
    env: dict[str, str] | None = None
    cwd: Path | None = None
    ready: Callable[[], bool] | None = None
    pass_fds: tuple[int, ...] = ()
    popen: subprocess.Popen | None = field(default=None, init=False, repr=False)

    @property
    def pid_path(self) -> Path:
        return self.run_dir / f"{self.name}.pid"

    @property
    def log_path(self) -> Path:
        return self.run_dir / f"{self.name}.log"

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen else None

    def start(self, timeout: float = 30.0) -> ManagedProcess:
        """Start the process in a new session and wait until it is ready.

        Raises
        ------
        ProcessError
            If the process exits early or is not ready within ``timeout`` seconds; the tail
            of its log is included in the message.
        """
        self.launch()
        deadline = time.monotonic() + timeout
        while True:
            if self.popen.poll() is not None:
                raise ProcessError(
                    f"{self.name} exited with code {self.popen.returncode} while starting; "
                    f"log {self.log_path}:\n{self.log_tail()}"
                )
            if self.ready is None or self.ready():
                return self
            if time.monotonic() > deadline:
                self.stop()
                raise ProcessError(
                    f"{self.name} was not ready after {timeout:.0f} s; "
                    f"log {self.log_path}:\n{self.log_tail()}"
                )
            time.sleep(0.1)

    def launch(self) -> ManagedProcess:
        """Start the process in a new session without waiting for it to be ready (a
        supervisor restarting it keeps watching the others meanwhile)."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "ab")  # noqa: SIM115 - the child owns it for its lifetime
        logger.info("starting %s: %s", self.name, " ".join(self.argv))
        self.popen = subprocess.Popen(
            list(self.argv),
            env=self.env,
            cwd=self.cwd,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # own process group: stop() reaches its children too
            pass_fds=self.pass_fds,
            preexec_fn=_die_with_parent,  # noqa: PLW1509 - only prctl, before exec
        )
        log.close()
        self.pid_path.write_text(f"{self.popen.pid}\n")
        return self

    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def stop(self, grace: float = 10.0) -> None:
        """End the process group: SIGTERM, then SIGKILL after ``grace`` seconds."""
        if self.popen is None:
            return
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, signal.SIGTERM)
            try:
                self.popen.wait(grace)
            except subprocess.TimeoutExpired:
                logger.warning("%s ignored SIGTERM for %.0f s; killing it", self.name, grace)
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(5)
        # The leader is gone; make sure no straggler of its group survives it.
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.popen.pid, signal.SIGKILL)
        self.pid_path.unlink(missing_ok=True)

    def log_tail(self, lines: int = 30) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except FileNotFoundError:
            return "(no log)"
        return "\n".join(text.splitlines()[-lines:])


_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: get SIGTERM when the process that started it dies, however
    it dies (``kill -9``, a closed terminal), so nothing outlives its supervisor (Linux)."""
    if sys.platform != "linux":
        return
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


_OUR_COMMANDS = ("redis-server", "celery", "errp.web_server", "daphne", "errp serve", "errp.cli")


def process_is_ours(
    pid: int,
    cwd_choices: tuple[Path, ...] | None = None,
    markers: tuple[str, ...] = _OUR_COMMANDS,
) -> bool:
    """Whether ``pid`` is alive and one of ErrP Lab's processes (its command line holds one of
    ``markers``), working in one of ``cwd_choices`` (a run folder, the platform folder) when
    they are given."""
    try:
        cmdline = (
            Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        )
        cwd = Path(os.readlink(f"/proc/{pid}/cwd"))
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, PermissionError, ProcessLookupError, IndexError):
        return False
    if state == "Z":
        return False
    if not any(marker in cmdline for marker in markers):
        return False
    return cwd_choices is None or any(cwd == choice.resolve() for choice in cwd_choices)


def stop_stale(run_dir: Path, names: tuple[str, ...]) -> list[str]:
    """Stop the processes an earlier run left behind in ``run_dir`` (their ``<name>.pid``
    names a live process of ours, by pid, command line and folder); remove stale pid files.

    Returns
    -------
    list of str
        One line per process stopped, e.g. ``"redis (pid 4242)"``.
    """
    stopped = []
    for name in names:
        pid_path = run_dir / f"{name}.pid"
        try:
            pid = int(pid_path.read_text().strip())
        except (FileNotFoundError, ValueError):
            continue
        if process_is_ours(pid, (run_dir, PLATFORM_DIR)):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pid, signal.SIGTERM)
            deadline = time.monotonic() + 10
            while process_is_ours(pid, (run_dir, PLATFORM_DIR)) and time.monotonic() < deadline:
                time.sleep(0.1)
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pid, signal.SIGKILL)
            stopped.append(f"{name} (pid {pid})")
        pid_path.unlink(missing_ok=True)
    return stopped


def _redis_ping(port: int) -> bool:
    import redis

    try:
        return bool(redis.Redis(host="127.0.0.1", port=port, socket_timeout=0.5).ping())
    except redis.RedisError:
        return False


def redis_process(port: int, run_dir: Path) -> ManagedProcess:
    """A private Redis on loopback: no persistence, pid and log under ``run_dir``."""
    binary = shutil.which("redis-server")
    if binary is None:
        raise ProcessError(
            "redis-server is not installed: install Debian's 'redis-server' package "
            "(apt-get install redis-server), or run 'make run', which installs it when it may."
        )
    argv = [
        binary,
        "--port", str(port),
        "--bind", "127.0.0.1",
        "--save", "",
        "--appendonly", "no",
        "--daemonize", "no",
        "--dir", str(run_dir),
        "--protected-mode", "yes",
    ]  # fmt: skip
    return ManagedProcess("redis", argv, run_dir, ready=lambda: _redis_ping(port))


def told_queues(text: str) -> dict[str, int]:
    """The job queues the platform tells (``manage.py job_queues``: ``queue size`` a line),
    each with the pool size of its worker. The supervisor and the test fixtures are told
    them; nothing here imports the platform."""
    pools = {}
    for line in text.splitlines():
        if line.strip():
            queue, size = line.split()
            pools[queue] = int(size)
    if not pools:
        raise ProcessError(f"the platform told no job queue: {text!r}")
    return pools


def worker_process(
    run_dir: Path,
    env: dict[str, str],
    *,
    name: str = "worker",
    queues: str,
    concurrency: int = 1,
    ready_timeout: float = 60.0,
) -> ManagedProcess:
    """A Celery worker of the platform's app, ready once it answers a control ping.

    ``queues``: comma-separated queue names (what the platform told: :func:`told_queues`).
    """
    hostname = f"{name}-{os.getpid()}@%h"
    argv = [
        sys.executable, "-m", "celery", "-A", "config", "worker",
        "--queues", queues,
        "--concurrency", str(concurrency),
        "--hostname", hostname,
        "--loglevel", "INFO",
        "--without-gossip", "--without-mingle",
    ]  # fmt: skip

    def ready() -> bool:
        return _worker_answers(env, name)

    return ManagedProcess(name, argv, run_dir, env=env, cwd=PLATFORM_DIR, ready=ready)


def _worker_answers(env: dict[str, str], name_prefix: str) -> bool:
    """Ask the broker in ``env`` whether a worker whose name starts with the prefix is up."""
    from kombu import Connection

    try:
        with Connection(env["REDIS_URL"], connect_timeout=1) as conn:
            conn.ensure_connection(max_retries=1)
            from celery import Celery

            probe = Celery(broker=env["REDIS_URL"], set_as_current=False)
            probe.conf.accept_content = ["json"]
            replies = probe.control.ping(timeout=0.5, connection=conn) or []
    except Exception:  # noqa: BLE001 - not ready yet, whatever the reason
        return False
    return any(next(iter(r)).startswith(f"{name_prefix}-") for r in replies)


def listening_sockets(host: str, port: int, count: int) -> list[socket.socket]:
    """``count`` sockets listening on the same ``host:port`` (``SO_REUSEPORT``), one per web
    process: the kernel spreads new connections evenly over them, where processes accepting
    from one shared socket would take them in bursts. The supervisor keeps them open, so a
    web process that is restarted finds the connections that queued meanwhile.

    Raises
    ------
    OSError
        The address is in use by something that is not ours, or cannot be bound.
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sockets = []
    try:
        for _ in range(count):
            sock = socket.socket(family, socket.SOCK_STREAM)
            sockets.append(sock)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            sock.bind((host, port))
            sock.listen(1024)
            sock.set_inheritable(True)
    except OSError:
        for sock in sockets:
            sock.close()
        raise
    return sockets


def web_process(
    port: int,
    run_dir: Path,
    env: dict[str, str],
    *,
    name: str = "web",
    host: str = "127.0.0.1",
    listening: socket.socket | None = None,
) -> ManagedProcess:
    """Daphne serving the platform's ASGI app on ``host:port`` (loopback by default; a reverse
    proxy on another machine needs the web process on an address it can reach).

    With ``listening`` (from :func:`listening_sockets`) the process serves that socket
    (``--fd``) and is ready once it beats in Redis (``errp.web_registry``): with several
    processes on one port, a connection to the port says nothing about this one.
    """
    # errp.web_server: Daphne with an access log that keeps no query-string values (study
    # URLs carry crowd-worker ids, PROLIFIC_PID and workerId, never stored in the clear).
    if listening is None:
        where = ["-b", host, "-p", str(port)]
        listen = f"{host}:{port}"
    else:
        where = ["--fd", str(listening.fileno())]
        listen = f"{host}:{port} (shared)"
    argv = [sys.executable, "-m", "errp.web_server", *where, "config.asgi:application"]
    env = {**env, "ERRP_WEB_NAME": name, "ERRP_WEB_LISTEN": listen}
    process = ManagedProcess(
        name, argv, run_dir, env=env, cwd=PLATFORM_DIR,
        pass_fds=() if listening is None else (listening.fileno(),),
    )  # fmt: skip
    if listening is None:
        probe = "127.0.0.1" if host in ("0.0.0.0", "::") else host
        process.ready = lambda: port_is_open(port, probe)
    else:
        from errp.web_registry import is_beating

        process.ready = lambda: (
            process.pid is not None and is_beating(env["REDIS_URL"], process.pid)
        )
    return process
