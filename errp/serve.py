"""``errp serve``: run the whole platform on this machine (what ``make run`` calls).

Starts, as separate supervised processes, a private Redis on a loopback non-default port
(no persistence; pid and log under ``var/``), a Celery worker per queue (``default``, ``rl``)
and ``--web-workers`` Daphne processes serving the ASGI app on one port (each on its own
``SO_REUSEPORT`` socket, so the kernel spreads participants over every core); migrates the
database first and prints the URLs and a staff login. Ctrl-C (or SIGTERM) stops every process
by pid: only an operator's stop ends the platform. Any process that dies (a web process, a
worker, the private Redis) is started again, after a back-off that doubles with each death
in a row (``ERRP_RESTART_BACKOFF_S``, capped at ``ERRP_RESTART_BACKOFF_MAX_S``; forgiven once
it has run ``ERRP_RESTART_STABLE_S`` seconds), while the rest keeps serving: a web process's
socket stays open, so its connections wait there or go to the others. Each death is logged
with the tail of the process's log, and the supervisor's view (which process is restarting,
how often it died, when it is tried next) is in Redis for ``/healthz``, which says
"degraded" and names the process while one is down.

On several machines (``deploy/README.md``), each host runs one role against the shared
PostgreSQL and Redis named by ``DATABASE_URL`` and ``REDIS_URL``: ``--role web`` (the web
processes only) behind the reverse proxy, ``--role worker`` (Celery workers only, ``--queues``)
on compute hosts; the database is migrated once per release (``python manage.py migrate``).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from errp.paths import REPO_ROOT, var_dir
from errp.processes import (
    ManagedProcess,
    ProcessError,
    listening_sockets,
    platform_env,
    port_is_open,
    process_is_ours,
    redis_process,
    stop_stale,
    told_queues,
    web_process,
    worker_process,
)
from errp.subcommands import plain_text
from errp.web_registry import SupervisorReporter

logger = logging.getLogger(__name__)

DEFAULT_WEB_PORT = 8000
DEFAULT_REDIS_PORT = 6390  # not Redis's 6379: the private instance must not meet a system one


def add_serve_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="run the platform: private Redis + Celery workers + Daphne (make run)",
        description=plain_text(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--port", type=int, default=int(os.environ.get("ERRP_PORT", DEFAULT_WEB_PORT)),
        help="HTTP port of the web server (default %(default)s, env ERRP_PORT)",
    )  # fmt: skip
    parser.add_argument(
        "--host", default=os.environ.get("ERRP_HOST", "127.0.0.1"),
        help="address the web server listens on (default %(default)s, env ERRP_HOST): keep "
        "loopback unless a reverse proxy on another machine forwards to it "
        "(then set ERRP_TRUSTED_PROXIES and DJANGO_ALLOWED_HOSTS)",
    )  # fmt: skip
    parser.add_argument(
        "--redis-port", type=int,
        default=int(os.environ.get("ERRP_REDIS_PORT", DEFAULT_REDIS_PORT)),
        help="port of the private Redis on 127.0.0.1 (default %(default)s, env ERRP_REDIS_PORT)",
    )  # fmt: skip
    parser.add_argument(
        "--web-workers", type=int,
        default=int(os.environ.get("ERRP_WEB_WORKERS", default_web_workers())),
        help="web (Daphne) processes sharing the port (default %(default)s: one per CPU core, "
        "env ERRP_WEB_WORKERS); each serves requests on one thread, so this is what lets a "
        "crowd study use every core",
    )  # fmt: skip
    parser.add_argument(
        "--role", choices=("all", "web", "worker"), default="all",
        help="all (default): everything on this machine, with a private Redis; web: only the "
        "web processes, worker: only Celery workers, both against the REDIS_URL and "
        "DATABASE_URL of the environment (several machines, deploy/README.md)",
    )  # fmt: skip
    parser.add_argument(
        "--queues", default=None,
        help="--role worker: comma-separated queues, a worker for each (default every job "
        "queue, as 'manage.py job_queues' tells them)",
    )  # fmt: skip
    parser.add_argument(
        "--no-worker", action="store_true", help="do not start a Celery worker on this machine"
    )
    parser.add_argument(
        "--no-demo",
        action="store_true",
        help="do not seed the demo lab (simulated sessions + decoding jobs) on a new platform",
    )
    parser.set_defaults(func=serve)


def _manage(*args: str, env: dict[str, str]) -> str:
    result = subprocess.run(
        [sys.executable, str(REPO_ROOT / "manage.py"), *args],
        env=env,
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        raise ProcessError(f"manage.py {' '.join(args)} failed:\n{result.stdout}{result.stderr}")
    return result.stdout


MANAGED = ("redis", "worker")
"""The fixed processes ``errp serve`` starts (pid files ``var/<name>.pid``); the workers of
the other queues are ``worker-<queue>`` and the web processes ``web-1`` ... ``web-N``
(:func:`left_behind`)."""
RESTART_BACKOFF_S = float(os.environ.get("ERRP_RESTART_BACKOFF_S", "1"))
"""Seconds before the first restart of a process that died; doubled with each death in a
row (a crash loop costs little and its log stays readable)."""
RESTART_BACKOFF_MAX_S = float(os.environ.get("ERRP_RESTART_BACKOFF_MAX_S", "60"))
"""The longest wait between two restarts of a process that keeps dying."""
RESTART_STABLE_S = float(os.environ.get("ERRP_RESTART_STABLE_S", "60"))
"""A process that has run this long is forgiven its earlier deaths (the back-off resets)."""
REPORT_EVERY_S = 2.0
"""How often the supervisor's view is written to Redis (``errp.web_registry``)."""


@dataclass
class Supervised:
    """What the supervisor knows of one of its processes.

    Attributes
    ----------
    process : ManagedProcess
        The process.
    deaths : int
        Deaths in a row, not yet forgiven by :data:`RESTART_STABLE_S` of running.
    next_start : float or None
        ``time.monotonic()`` of the next start while it is down; None while it runs.
    started_at : float
        When it was last started.
    last_code : int or None
        Its last exit code.
    """

    process: ManagedProcess
    deaths: int = 0
    next_start: float | None = None
    started_at: float = field(default_factory=time.monotonic)
    last_code: int | None = None
    release: Callable[[], None] | None = None
    """For a web process: close its listening socket, so that while it keeps dying the
    kernel gives new connections to the other web processes instead of queuing them."""
    renew: Callable[[], ManagedProcess] | None = None
    """For a web process whose socket was released: a new socket and a process for it."""
    released: bool = False

    def backoff(self) -> float:
        """Seconds to wait before the next start, after :attr:`deaths` deaths in a row."""
        return min(RESTART_BACKOFF_S * 2 ** max(self.deaths - 1, 0), RESTART_BACKOFF_MAX_S)

    def state(self, redis_url: str | None) -> str:
        """``up``, ``starting`` (a web process not yet beating) or ``restarting`` (down)."""
        if self.next_start is not None or not self.process.alive():
            return "restarting"
        if self.process.name.startswith("web-") and redis_url:
            from errp.web_registry import is_beating

            if not is_beating(redis_url, self.process.pid):
                return "starting"
        return "up"

    def report(self, redis_url: str | None, now: float) -> dict:
        return {
            "name": self.process.name,
            "pid": self.process.pid,
            "state": self.state(redis_url),
            "deaths": self.deaths,
            "last_code": self.last_code,
            "next_start_in_s": (
                None if self.next_start is None else round(max(self.next_start - now, 0), 1)
            ),
            "log": str(self.process.log_path),
        }


def _release_web(sockets: list, index: int) -> None:
    """Close the listening socket now at ``sockets[index]`` (the latest one: renewed
    sockets take the place of the old)."""
    sockets[index].close()


def _renew_web(
    sockets: list, index: int, host: str, port: int, run_dir: Path, env: dict[str, str]
) -> ManagedProcess:
    """A new listening socket in place of ``sockets[index]`` and a web process for it."""
    sockets[index].close()
    sockets[index] = listening_sockets(host, port, 1)[0]
    return web_process(
        port, run_dir, env, name=f"web-{index + 1}", host=host, listening=sockets[index]
    )


def supervise_once(watched: list[Supervised], now: float) -> None:
    """One look at every process: note a death and when to try again, start what is due,
    forgive the deaths of a process that has run long enough."""
    for entry in watched:
        process = entry.process
        if entry.next_start is not None:
            if now < entry.next_start:
                continue
            entry.next_start = None
            entry.started_at = now
            process.stop()  # the group of the dead one: no straggler keeps its resources
            try:
                if entry.released and entry.renew is not None:
                    entry.process = process = entry.renew()
                    entry.released = False
                process.launch()
            except OSError as error:
                logger.error("%s could not be started: %s", process.name, error)
                entry.deaths += 1
                entry.next_start = now + entry.backoff()
            continue
        if process.alive():
            if entry.deaths and now - entry.started_at >= RESTART_STABLE_S:
                logger.info("%s has run %.0f s: its earlier deaths are forgiven",
                            process.name, now - entry.started_at)  # fmt: skip
                entry.deaths = 0
            continue
        entry.deaths += 1
        entry.last_code = process.popen.returncode if process.popen else None
        delay = entry.backoff()
        entry.next_start = now + delay
        if entry.deaths >= 2 and entry.release is not None and not entry.released:
            # A crash loop, not a one-off: connections queued on its socket would wait for
            # it (or be lost with it); the other web processes take them instead.
            entry.release()
            entry.released = True
        logger.warning(
            "%s stopped (code %s); starting it again in %.1f s (%d death%s in a row). "
            "Log %s:\n%s",
            process.name, entry.last_code, delay, entry.deaths,
            "" if entry.deaths == 1 else "s", process.log_path, process.log_tail(5),
        )  # fmt: skip


def default_web_workers() -> int:
    """One web process per CPU core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def left_behind(run_dir: Path) -> tuple[str, ...]:
    """The web processes and workers an earlier run left pid files for (``web-<n>.pid``,
    ``worker-<queue>.pid``, ...): their number depends on the options of that run."""
    names = {p.stem for pattern in ("web*.pid", "worker*.pid") for p in run_dir.glob(pattern)}
    return tuple(sorted(names - set(MANAGED)))


def _take_over_run_dir(run_dir: Path) -> int | None:
    """Refuse (1) while another live ``errp serve`` owns ``run_dir``; otherwise stop what an
    earlier one left behind (a ``kill -9``, a closed terminal) and record this supervisor."""
    run_dir.mkdir(parents=True, exist_ok=True)
    supervisor = run_dir / "serve.pid"
    try:
        other = int(supervisor.read_text().strip())
    except (FileNotFoundError, ValueError):
        other = None
    supervising = other is not None and process_is_ours(
        other, markers=("errp serve", "errp.cli serve")
    )
    if supervising and other != os.getpid():
        logger.error(
            "another 'errp serve' (pid %d) is running with %s: stop it first (Ctrl-C in its "
            "terminal, or kill %d)", other, run_dir, other,
        )  # fmt: skip
        return 1
    for line in stop_stale(run_dir, MANAGED + left_behind(run_dir)):
        print(f"Stopped {line}, left running by an earlier 'errp serve'.", flush=True)
    supervisor.write_text(f"{os.getpid()}\n")
    return None


def serve(args: argparse.Namespace) -> int:
    if args.web_workers < 1:
        logger.error("--web-workers must be at least 1 (got %d)", args.web_workers)
        return 2
    shared = args.role != "all"
    if shared and not (os.environ.get("REDIS_URL") and os.environ.get("DATABASE_URL")):
        logger.error(
            "--role %s needs the shared REDIS_URL and DATABASE_URL in the environment "
            "(every host of the platform uses the same two)", args.role,
        )  # fmt: skip
        return 2
    run_dir = var_dir()
    refused = _take_over_run_dir(run_dir)
    if refused is not None:
        return refused
    ports = []
    if args.role in ("all", "web"):
        ports.append((args.port, "web server"))
    if args.role == "all":
        ports.append((args.redis_port, "private Redis"))
    for port, what in ports:
        if port_is_open(port):
            logger.error(
                "port %d (for the %s) is already in use on 127.0.0.1: is another 'make run' "
                "going? Stop it, or choose another port (--port / --redis-port).",
                port,
                what,
            )
            return 1

    env = platform_env(None if shared else {"REDIS_URL": f"redis://127.0.0.1:{args.redis_port}/0"})
    database = env.get("DATABASE_URL") or f"sqlite:///{run_dir / 'errp.sqlite3'}"
    print(f"ErrP Lab: database {database.split('@')[-1]}, state in {run_dir}", flush=True)
    if shared:
        login = "staff login     (as set up on the shared database)"
    else:
        print("Migrating the database ...", flush=True)
        _manage("migrate", "--noinput", env=env)
        login = _manage("ensure_staff", env=env).strip()

    processes: list[ManagedProcess] = []
    sockets: list = []

    def stop_all(*_: object) -> None:
        for process in reversed(processes):
            process.stop()
        for sock in sockets:
            sock.close()

    stop_requested = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        # While supervising, only a flag: an exception raised from a signal handler lands
        # wherever the main thread is, and one landing in a finaliser (a dead process's
        # Popen.__del__) is swallowed, and the operator's stop with it.
        stop_requested.set()
        if not supervising.is_set():
            raise KeyboardInterrupt

    supervising = threading.Event()

    # Explicitly, all three: a closed terminal (SIGHUP) or a 'kill' (SIGTERM) stops every
    # part as Ctrl-C does, and SIGINT works even where a shell started us with it ignored.
    for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        signal.signal(signum, on_signal)
    reporter = None
    try:
        if not shared:
            processes.append(redis_process(args.redis_port, run_dir).start())
        if args.role == "worker" and args.queues:
            concurrency = int(os.environ.get("ERRP_WORKER_CONCURRENCY", "2"))
            pools = dict.fromkeys(args.queues.split(","), concurrency)
        elif args.role in ("all", "worker") and not args.no_worker:
            # One worker per queue the platform tells (manage.py job_queues), so a long RL
            # sweep or reproduction (queue rl) never starves decoder jobs (queue default).
            # Add workers on other machines for more (README, "Lab jobs, workers and storage").
            pools = told_queues(_manage("job_queues", env=env))
        else:
            pools = {}
        for number, (queue, concurrency) in enumerate(pools.items()):
            name = "worker" if number == 0 and not args.queues else f"worker-{queue}"
            processes.append(
                worker_process(
                    run_dir, env, name=name, queues=queue, concurrency=concurrency
                ).start(timeout=90)
            )
        if args.role in ("all", "web"):
            sockets.extend(listening_sockets(args.host, args.port, args.web_workers))
        for number, sock in enumerate(sockets, start=1):
            web = web_process(
                args.port, run_dir, env, name=f"web-{number}", host=args.host, listening=sock
            )
            processes.append(web.start(timeout=60))
        demo = (
            _manage("seed_demo_lab", env=env).strip()
            if not (args.no_demo or shared)
            else "demo lab      off"
        )
        base = f"http://127.0.0.1:{args.port}"
        if args.role == "worker":
            names = ", ".join(p.name for p in processes)
            print(
                f"\nErrP Lab workers are running: {names}\n  logs            {run_dir}\n"
                "Press Ctrl-C to stop.",
                flush=True,
            )
        else:
            print(
                "\nErrP Lab is running:\n"
                f"  home            {base}/\n"
                f"  study demo      {base}/study/demo/\n"
                f"  dashboards      {base}/dashboards/  (staff)\n"
                f"  admin           {base}/admin/\n"
                f"  health          {base}/healthz\n"
                f"  {login}\n"
                f"  {demo}\n"
                f"  web processes   {args.web_workers} on port {args.port}\n"
                f"  logs            {run_dir}/{{redis,worker,worker-rl,web-N}}.log\n"
                "Press Ctrl-C to stop.",
                flush=True,
            )
        watched = []
        for process in processes:
            entry = Supervised(process)
            if process.name.startswith("web-"):
                index = int(process.name.removeprefix("web-")) - 1
                entry.release = partial(_release_web, sockets, index)
                entry.renew = partial(
                    _renew_web, sockets, index, args.host, args.port, run_dir, env
                )
            watched.append(entry)
        redis_url = env.get("REDIS_URL")
        reporter = SupervisorReporter(redis_url)
        supervising.set()
        while not stop_requested.is_set():
            now = time.monotonic()
            supervise_once(watched, now)
            if reporter.due(now):
                reporter.write([entry.report(redis_url, now) for entry in watched], now)
            stop_requested.wait(0.5)
        print("\nStopping ...", flush=True)
        return 0
    except KeyboardInterrupt:
        print("\nStopping ...", flush=True)
        return 0
    except ProcessError as error:
        logger.error("%s", error)
        return 1
    finally:
        for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
            signal.signal(signum, signal.SIG_IGN)  # a second signal must not cut the stop short
        stop_all()
        if reporter is not None:
            reporter.clear()
        (run_dir / "serve.pid").unlink(missing_ok=True)
        print("All ErrP Lab processes stopped.", flush=True)
