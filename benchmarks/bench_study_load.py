"""Load benchmark of the study's participant API: N simulated participants at the 0.5 s pace.

Each simulated participant does what the study page does, over its own keep-alive HTTP/1.1
connection (a small asyncio client; no extra package): opens the study link, consents, loads
its session, then "sees" one move every 0.5 s and records it (with a response for most),
sending the records in batches by the page's own rule (10 records or 5 s, ``store.js``),
re-sending 5 % of the batches as if their answer had been lost, and retrying failures with
back-off. At the end it sends what is left, a survey per instance, and asks to complete.

It starts its own Redis and Daphne (``errp.processes``) on a fresh database - SQLite as the
platform ships it (rollback journal), the same in WAL mode, and PostgreSQL when one answers at
``--postgres`` (a database ``errp_bench`` is created there and dropped afterwards) - and checks from the database that no acknowledged record is lost
and none is stored twice. It reports the request latency seen by the clients (loopback) and
the server's own time per request (the API's ``Server-Timing`` header), p50/p95/p99/max.

    .venv/bin/python benchmarks/bench_study_load.py            # 200 participants, 2 minutes
    .venv/bin/python benchmarks/bench_study_load.py --quick    # 40 participants, 20 s
    .venv/bin/python benchmarks/bench_study_load.py --participants 500 --duration 120 \
        --databases postgresql                                   # the issue's goal
    .venv/bin/python benchmarks/bench_study_load.py --sweep 100,250,500,1000 \
        --databases postgresql --duration 60                     # saturation

The web tier is started as ``errp serve`` starts it: ``--web-workers`` Daphne processes (one
per core by default) sharing the port; ``--web-workers 1`` gives the single process of old.
The CPU share of the load generator (its own process, user + system time over the elapsed
time and the cores) is reported beside the figures: on one machine it competes with the
server.

Writes ``benchmarks/results/study_load.json`` (or ``--output``). Each result carries the web
processes' CPU (share of the machine, and milliseconds per request) beside the load
generator's, from ``/proc``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import platform as _stdlib_platform  # noqa: F401 - keep the stdlib module importable first
import random
import re
import shutil
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import parse_qs, urlencode, urlsplit

REPO = Path(__file__).resolve().parent.parent

from errp.processes import (  # noqa: E402
    free_port,
    listening_sockets,
    platform_env,
    redis_process,
    web_process,
)
from errp.serve import default_web_workers  # noqa: E402

FLUSH_COUNT = 10  # frontend/static/studies/store.js
FLUSH_S = 5.0
RESEND_FRACTION = 0.05
SLUG = "load"
ENV_REPORT = {
    "type": "env", "user_agent": "Mozilla/5.0 (X11; Linux x86_64) Chrome/131.0 bench",
    "browser": "Chrome 131", "os": "Linux", "coi": True, "timer_res_ms": 0.005,
    "refresh_hz": 60.0, "screen_w": 1920, "screen_h": 1080, "dpr": 1,
}  # fmt: skip
FRAME_FIGURES = {
    "mean": 16.67, "sd": 0.4, "median": 16.67, "p95": 17.1, "max": 20.0, "dropped": 0,
    "late_onsets": 0, "hidden": 0,
}  # fmt: skip
SURVEY = {
    "comfort": 4,
    "able_all": False,
    "ideal_interval": "1.0-1.5 s",
    "shorter_accuracy": 2,
    "shorter_burden": 4,
    "longer_accuracy": 4,
    "longer_burden": 2,
}


# ------------------------------------------------------------------ a tiny HTTP/1.1 client
class Connection:
    """One keep-alive HTTP/1.1 connection (what a browser tab mostly uses for one origin)."""

    def __init__(self, host: str, port: int, tls=None) -> None:
        self.host, self.port, self.tls = host, port, tls
        self.reader = self.writer = None

    async def open(self) -> None:
        self.reader, self.writer = await asyncio.open_connection(self.host, self.port, ssl=self.tls)

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            with contextlib.suppress(Exception):
                await self.writer.wait_closed()
        self.reader = self.writer = None

    async def request(self, method: str, path: str, body: bytes = b"", headers=None):
        """Returns ``(status, headers, body, seconds)``; reconnects once if the server closed."""
        for attempt in (0, 1):
            if self.writer is None:
                await self.open()
            started = time.perf_counter()
            try:
                lines = [f"{method} {path} HTTP/1.1", f"Host: {self.host}:{self.port}"]
                for name, value in (headers or {}).items():
                    lines.append(f"{name}: {value}")
                lines.append(f"Content-Length: {len(body)}")
                self.writer.write(("\r\n".join(lines) + "\r\n\r\n").encode() + body)
                await self.writer.drain()
                status_line = await self.reader.readline()
                if not status_line:
                    raise ConnectionResetError("closed by the server")
                status = int(status_line.split()[1])
                response_headers = {}
                while True:
                    line = await self.reader.readline()
                    if line in (b"\r\n", b""):
                        break
                    name, _, value = line.decode("latin-1").partition(":")
                    response_headers[name.strip().lower()] = value.strip()
                if "content-length" in response_headers:
                    data = await self.reader.readexactly(int(response_headers["content-length"]))
                elif response_headers.get("transfer-encoding") == "chunked":
                    data = b""
                    while True:
                        size = int((await self.reader.readline()).strip(), 16)
                        chunk = await self.reader.readexactly(size + 2)
                        if size == 0:
                            break
                        data += chunk[:-2]
                else:
                    data = await self.reader.read()
                    await self.close()
                if response_headers.get("connection", "").lower() == "close":
                    await self.close()
                return status, response_headers, data, time.perf_counter() - started
            except (ConnectionError, asyncio.IncompleteReadError, OSError):
                await self.close()
                if attempt:
                    raise
        raise AssertionError("unreachable")


class Stats:
    def __init__(self) -> None:
        self.client: dict[str, list[float]] = {}
        self.server: dict[str, list[float]] = {}
        self.statuses: dict[str, dict[int, int]] = {}
        self.at: dict[str, list[float]] = {}  # when each request ended (s since the start)
        self.started = time.monotonic()
        self.steady_client: list[float] = []
        self.steady_server: list[float] = []
        self.steady_after = float("inf")

    def add(self, kind: str, status: int, seconds: float, headers: dict) -> None:
        self.client.setdefault(kind, []).append(seconds * 1000)
        self.at.setdefault(kind, []).append(time.monotonic() - self.started)
        self.statuses.setdefault(kind, {}).setdefault(status, 0)
        self.statuses[kind][status] += 1
        timing = headers.get("server-timing", "")
        match = re.search(r"dur=([0-9.]+)", timing)
        if match:
            self.server.setdefault(kind, []).append(float(match.group(1)))
        if kind == "records" and time.monotonic() - self.started >= self.steady_after:
            self.steady_client.append(seconds * 1000)
            if match:
                self.steady_server.append(float(match.group(1)))


def percentiles(values: list[float]) -> dict:
    if not values:
        return {}
    ordered = sorted(values)

    def at(q: float) -> float:
        return round(ordered[min(len(ordered) - 1, int(q * len(ordered)))], 2)

    return {
        "n": len(values),
        "mean": round(statistics.fmean(values), 2),
        "p50": at(0.50),
        "p95": at(0.95),
        "p99": at(0.99),
        "max": round(ordered[-1], 2),
    }


# ------------------------------------------------------------------ one participant
class Participant:
    def __init__(
        self, index: int, host: str, port: int, stats: Stats, rng: random.Random, tls=None
    ) -> None:
        self.index, self.stats, self.rng = index, stats, rng
        self.conn = Connection(host, port, tls)
        self.origin = f"{'https' if tls else 'http'}://{host}:{port}"
        self.token = ""
        self.session = ""
        self.seq = 0
        self.batch = 0
        self.pending: list[dict] = []
        self.acked: dict[int, tuple] = {}  # seq -> natural key of acknowledged move records
        self.sent_moves: dict[int, tuple] = {}
        self.resent_records = 0
        self.server_duplicates = 0
        self.failures = 0
        self.completed = False
        self.last_flush = time.monotonic()
        self.closing = False
        self.wake = asyncio.Event()
        self.late_moves = 0

    async def call(self, kind, method, path, body=b"", headers=None):
        status, response_headers, data, seconds = await self.conn.request(
            method, path, body, headers
        )
        self.stats.add(kind, status, seconds, response_headers)
        return status, response_headers, data

    def api_headers(self) -> dict:
        return {"Authorization": f"Bearer {self.token}", "Content-Type": "application/json"}

    async def admit(self) -> dict:
        query = urlencode(
            {"PROLIFIC_PID": f"bench{self.index:05d}x", "STUDY_ID": "bench", "SESSION_ID": "s"}
        )
        status, _, html = await self.call("entry", "GET", f"/study/{SLUG}/?{query}")
        assert status == 200, (status, html[:300])
        blob = re.search(rb'name="entry" value="([^"]+)"', html).group(1).decode()
        form = urlencode({"entry": blob, "decision": "accept"}).encode()
        status, headers, _ = await self.call(
            "consent",
            "POST",
            f"/study/{SLUG}/consent/",
            form,
            {
                "Content-Type": "application/x-www-form-urlencoded",
                "Origin": self.origin,
                "Sec-Fetch-Site": "same-origin",
            },
        )
        assert status == 303, status
        self.token = parse_qs(urlsplit(headers["location"]).fragment)["t"][0]
        status, _, data = await self.call(
            "session", "GET", f"/study/{SLUG}/api/session?resume=1", headers=self.api_headers()
        )
        assert status == 200, status
        state = json.loads(data)
        self.session = state["session"]
        return state

    async def send(self, records: list[dict], batch: int) -> bool:
        body = json.dumps({"batch": batch, "records": records}).encode()
        for attempt in range(8):
            try:
                status, headers, data = await self.call(
                    "records", "POST", f"/study/{SLUG}/api/records", body, self.api_headers()
                )
            except OSError:
                status, headers, data = 0, {}, b""
            if status == 200:
                answer = json.loads(data)
                self.server_duplicates += answer["duplicates"]
                for record in records:
                    if record["type"] == "move":
                        self.acked[record["seq"]] = self.sent_moves[record["seq"]]
                return True
            self.failures += 1
            retry = float(headers.get("retry-after", 0) or 0)
            await asyncio.sleep(max(retry, min(15.0, 0.5 * 2**attempt)))
        return False

    async def sender(self) -> None:
        """Sends batches in the background, as the page does: the moves keep their pace
        whatever the server's answer time (records wait in the outbox meanwhile)."""
        while True:
            due = self.last_flush + FLUSH_S
            if self.pending and (len(self.pending) >= FLUSH_COUNT or time.monotonic() >= due):
                records, self.pending = self.pending[:100], self.pending[100:]
                self.batch += 1
                self.last_flush = time.monotonic()
                await self.send(records, self.batch)
                if self.rng.random() < RESEND_FRACTION:  # the answer "got lost": send again
                    self.resent_records += len(records)
                    await self.send(records, self.batch)
                continue
            if self.closing and not self.pending:
                return
            self.wake.clear()
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(self.wake.wait(), timeout=0.25)

    def record(self, record: dict) -> None:
        self.seq += 1
        record["seq"] = self.seq
        self.pending.append(record)
        if len(self.pending) >= FLUSH_COUNT:
            self.wake.set()
        if record["type"] == "move":
            self.sent_moves[self.seq] = (
                record["phase"],
                record["instance"],
                record["trial"],
                record["move"],
            )

    async def run(self, *, duration: float, pace: float, ramp: float) -> None:
        await asyncio.sleep(self.rng.uniform(0, ramp))
        sender = None
        try:
            state = await self.admit()
            self.last_flush = start = time.monotonic()
            sender = asyncio.create_task(self.sender())
            onset = 1000.0
            units = [
                (i, t, len(moves))
                for i, inst in enumerate(state["plan"]["instances"])
                for t, moves in enumerate(inst["trials"])
            ]
            shown = 0
            finished_plan = True
            self.record(dict(ENV_REPORT))  # what the page sends once loaded
            for instance, trial, n_moves in units:
                for move in range(n_moves):
                    due = start + shown * pace
                    if due - start > duration:
                        finished_plan = False
                        break
                    wait = due - time.monotonic()
                    if wait > 0:
                        await asyncio.sleep(wait)
                    elif wait < -0.05:
                        self.late_moves += 1  # the load generator itself fell behind
                    shown += 1
                    onset += pace * 1000
                    answered = self.rng.random() < 0.85
                    latency = self.rng.uniform(150, 450)
                    self.record(
                        {
                            "type": "move",
                            "phase": "main",
                            "instance": instance,
                            "trial": trial,
                            "move": move,
                            "onset": onset,
                            "scheduled": onset - 0.3,
                            "origin": 1.7e12,
                            "response": self.rng.choice(["correct", "wrong"]) if answered else None,
                            "response_ts": onset + latency if answered else None,
                            "extra_presses": 0,
                            "interrupted": False,
                        }
                    )
                # The page's frame report at the end of each trial (60 Hz, clean).
                frames = max(1, int(n_moves * pace * 60))
                self.record({"type": "frames", "scope": "instance", "instance": instance,
                             "trial": trial, "frames": frames, **FRAME_FIGURES})  # fmt: skip
                if not finished_plan:
                    break
            if finished_plan:
                for instance in range(len(state["plan"]["instances"])):
                    self.record({"type": "survey", "instance": instance, "answers": SURVEY})
            self.closing = True
            self.wake.set()
            await sender
            sender = None
            if finished_plan:
                status, _, _ = await self.call(
                    "complete", "POST", f"/study/{SLUG}/api/complete", b"{}", self.api_headers()
                )
                self.completed = status == 200
        finally:
            if sender is not None:
                sender.cancel()
            await self.conn.close()


# ------------------------------------------------------------------ one database
def _manage(env: dict, *args: str, code: str | None = None) -> str:
    argv = [sys.executable, str(REPO / "manage.py"), *args]
    if code is not None:
        argv += ["-c", code]
    return subprocess.run(
        argv, env=env, cwd=REPO, check=True, capture_output=True, text=True
    ).stdout


CREATE_STUDY = """
from studies.models import Study
Study.objects.filter(slug="load").delete()
Study.objects.create(slug="load", title="Load", intervals_s=[0.5], trials_per_instance=5,
                     max_moves_per_trial=48, practice_moves=0)  # <= 240 moves: 2 min at 0.5 s
"""


def _counts_sql() -> str:
    return (
        "SELECT s.public_id, COUNT(m.id), COUNT(DISTINCT m.phase || ':' || m.instance || ':' || "
        "m.trial || ':' || m.move), COUNT(DISTINCT m.seq) FROM studies_studysession s "
        "LEFT JOIN studies_moveevent m ON m.session_id = s.id GROUP BY s.public_id"
    )


def _database_rows(database_url: str) -> dict[str, tuple[int, int, int]]:
    if database_url.startswith("sqlite:///"):
        connection = sqlite3.connect(database_url[len("sqlite:///") :])
    else:
        import psycopg

        connection = psycopg.connect(database_url.replace("postgres://", "postgresql://"))
    try:
        rows = connection.execute(_counts_sql()).fetchall()
        keys = {}
        for public_id, *_ in rows:
            keys[str(public_id).replace("-", "")] = None
        moves = connection.execute(
            "SELECT s.public_id, m.phase, m.instance, m.trial, m.move, m.seq "
            "FROM studies_moveevent m JOIN studies_studysession s ON m.session_id = s.id"
        ).fetchall()
    finally:
        connection.close()
    held: dict[str, set] = {}
    for public_id, phase, instance, trial, move, seq in moves:
        held.setdefault(str(public_id).replace("-", ""), set()).add(
            (seq, (phase, instance, trial, move))
        )
    return {
        str(pid).replace("-", ""): (total, distinct, seqs) for pid, total, distinct, seqs in rows
    }, held


def _postgres_database(admin_url: str, name: str, *, drop_only: bool = False) -> str | None:
    import psycopg

    try:
        connection = psycopg.connect(
            admin_url.replace("postgres://", "postgresql://"), autocommit=True, connect_timeout=3
        )
    except Exception as error:  # noqa: BLE001 - no PostgreSQL here: the benchmark skips it
        print(f"   (no PostgreSQL at {admin_url}: {error})")
        return None
    with connection:
        connection.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        if not drop_only:
            connection.execute(f'CREATE DATABASE "{name}"')
    base = admin_url.rsplit("/", 1)[0]
    return f"{base}/{name}"


async def _load(port: int, n: int, duration: float, pace: float, ramp: float, seed: int, tls=None):
    """Play ``n`` participants against ``127.0.0.1:port`` (over TLS with the ``ssl.SSLContext``
    ``tls``: a reverse proxy in front); returns ``(participants, stats, elapsed_s, errors)``."""
    stats = Stats()
    stats.steady_after = ramp + 20.0  # every participant admitted and loaded a while ago
    rng = random.Random(seed)
    participants = [
        Participant(i, "127.0.0.1", port, stats, random.Random(rng.random()), tls) for i in range(n)
    ]
    started = time.monotonic()
    results = await asyncio.gather(
        *(p.run(duration=duration, pace=pace, ramp=ramp) for p in participants),
        return_exceptions=True,
    )
    elapsed = time.monotonic() - started
    errors = [repr(r) for r in results if isinstance(r, BaseException)]
    return participants, stats, elapsed, errors


def _process_cpu_s(pids: list[int]) -> float:
    """User + system CPU seconds the processes ``pids`` used so far (Linux /proc)."""
    ticks = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in pids:
        with contextlib.suppress(FileNotFoundError, IndexError, ValueError):
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / ticks
    return total


def _database_pids() -> list[int]:
    """The PostgreSQL server's processes on this machine (their ``comm`` is ``postgres``)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/comm"):
        with contextlib.suppress(OSError):
            if stat.read_text().strip() == "postgres":
                pids.append(int(stat.parent.name))
    return pids


def _machine_busy_s() -> tuple[float, float]:
    """(CPU seconds of every core so far that were not idle, of them stolen by the host)."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    ticks = os.sysconf("SC_CLK_TCK")
    idle = fields[3] + fields[4]  # idle + iowait
    steal = fields[7] if len(fields) > 7 else 0
    return (sum(fields[:8]) - idle) / ticks, steal / ticks


def _own_cpu_s() -> float:
    import resource

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def run_one(label: str, database_url: str, args) -> dict:
    work = Path(tempfile.mkdtemp(prefix=f"errp-bench-{label}-"))
    redis_port, web_port = free_port(), free_port()
    env = platform_env(
        {
            "ERRP_VAR_DIR": str(work / "var"),
            "REDIS_URL": f"redis://127.0.0.1:{redis_port}/0",
            "DATABASE_URL": database_url,
            "ERRP_STUDY_ENTRY_RATE": "1000000/60",  # one address plays every participant
            "ERRP_LOG_LEVEL": "WARNING",
        }
    )
    env.pop("DJANGO_DEBUG", None)
    (work / "var").mkdir(parents=True)
    if database_url.startswith("sqlite"):
        env["DATABASE_URL"] = database_url = f"sqlite:///{work / 'var' / 'bench.sqlite3'}"
    redis = redis_process(redis_port, work / "redis").start(timeout=20)
    webs, sockets = [], []
    try:
        _manage(env, "migrate", "--verbosity", "0")
        _manage(env, "shell", code=CREATE_STUDY)
        if label == "sqlite-rollback":  # the journal of old, for comparison (persistent)
            with sqlite3.connect(database_url[len("sqlite:///") :]) as connection:
                connection.execute("PRAGMA journal_mode=DELETE")
            env["ERRP_SQLITE_JOURNAL"] = "DELETE"
        sockets = listening_sockets("127.0.0.1", web_port, args.web_workers)
        for number, sock in enumerate(sockets, start=1):
            web = web_process(
                web_port, work / "web", env, name=f"web-{number}", listening=sock
            ).start(timeout=60)
            webs.append(web)
        print(
            f"== {label}: {args.participants} participants, {args.duration:.0f} s at "
            f"{args.pace} s, {args.web_workers} web processes"
        )
        cpu_before, web_cpu_before = _own_cpu_s(), _process_cpu_s([w.pid for w in webs])
        database_cpu_before = _process_cpu_s(_database_pids())
        busy_before, steal_before = _machine_busy_s()
        participants, stats, elapsed, errors = asyncio.run(
            _load(web_port, args.participants, args.duration, args.pace, args.ramp, args.seed)
        )
        load_generator_cpu = (_own_cpu_s() - cpu_before) / elapsed / (os.cpu_count() or 1)
        web_cpu = _process_cpu_s([w.pid for w in webs]) - web_cpu_before
        # Backends that ended during the run are missed: a lower bound (the pool keeps them).
        database_cpu = max(0.0, _process_cpu_s(_database_pids()) - database_cpu_before)
        busy_after, steal_after = _machine_busy_s()
    finally:
        for web in webs:
            web.stop()
        for sock in sockets:
            sock.close()
        redis.stop()
    counts, held = _database_rows(database_url)
    lost = duplicated = unacked = 0
    for p in participants:
        rows = counts.get(p.session.replace("-", ""), (0, 0, 0))
        duplicated += rows[0] - rows[1]
        stored = held.get(p.session.replace("-", ""), set())
        stored_keys = {key for _, key in stored}
        lost += sum(1 for key in p.acked.values() if key not in stored_keys)
        unacked += len(set(p.sent_moves) - set(p.acked))
    moves_sent = sum(len(p.sent_moves) for p in participants)
    result = {
        "database": label,
        "web_workers": args.web_workers,
        "participants": args.participants,
        "duration_s": args.duration,
        "pace_s": args.pace,
        "elapsed_s": round(elapsed, 1),
        "moves_sent": moves_sent,
        "moves_acknowledged": sum(len(p.acked) for p in participants),
        "moves_in_database": sum(c[0] for c in counts.values()),
        "lost": lost,
        "duplicated_in_database": duplicated,
        "unacknowledged": unacked,
        "records_resent": sum(p.resent_records for p in participants),
        "duplicates_reported_by_server": sum(p.server_duplicates for p in participants),
        "failed_requests_retried": sum(p.failures for p in participants),
        "completed_sessions": sum(p.completed for p in participants),
        "moves_late_by_the_load_generator": sum(p.late_moves for p in participants),
        "client_errors": errors[:5],
        "statuses": {k: {str(s): n for s, n in v.items()} for k, v in stats.statuses.items()},
        "client_ms": {k: percentiles(v) for k, v in stats.client.items()},
        "server_ms": {k: percentiles(v) for k, v in stats.server.items()},
        "steady_state_after_s": stats.steady_after,
        "records_steady_client_ms": percentiles(stats.steady_client),
        "records_steady_server_ms": percentiles(stats.steady_server),
        "requests_per_s": round(sum(len(v) for v in stats.client.values()) / elapsed, 1),
        "records_requests_per_s": round(len(stats.client.get("records", [])) / elapsed, 1),
        "load_generator_cpu_share": round(load_generator_cpu, 3),
        "web_cpu_share": round(web_cpu / elapsed / (os.cpu_count() or 1), 3),
        "database_cpu_share": (
            round(database_cpu / elapsed / (os.cpu_count() or 1), 3)
            if label == "postgresql"
            else None
        ),
        "machine_busy_share": round(
            (busy_after - busy_before) / elapsed / (os.cpu_count() or 1), 3
        ),
        "machine_steal_share": round(
            (steal_after - steal_before) / elapsed / (os.cpu_count() or 1), 3
        ),
        "web_cpu_ms_per_request": round(
            1000 * web_cpu / max(1, sum(len(v) for v in stats.client.values())), 2
        ),
    }
    if args.keep:
        print(f"   kept {work}")
    else:
        shutil.rmtree(work, ignore_errors=True)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="40 participants for 20 s")
    parser.add_argument("--participants", type=int, default=200)
    parser.add_argument("--duration", type=float, default=120.0, help="seconds of moves")
    parser.add_argument("--pace", type=float, default=0.5, help="seconds between moves")
    parser.add_argument("--ramp", type=float, default=10.0, help="spread of the arrivals (s)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument(
        "--postgres",
        default=os.environ.get("ERRP_BENCH_POSTGRES", "postgres://127.0.0.1:5432/test"),
        help="a PostgreSQL to create the benchmark database on ('' skips it)",
    )
    parser.add_argument(
        "--databases",
        default="sqlite,postgresql",
        help="sqlite (as shipped: WAL; 'sqlite-wal' is the same), sqlite-rollback (the "
        "rollback journal of old), postgresql (with the web processes' connection pool)",
    )
    parser.add_argument(
        "--web-workers", type=int, default=default_web_workers(),
        help="web processes sharing the port (default %(default)s: one per core, as errp serve)",
    )  # fmt: skip
    parser.add_argument(
        "--sweep", default="",
        help="comma-separated participant counts, run one after another on each database "
        "(a saturation sweep; replaces --participants)",
    )  # fmt: skip
    parser.add_argument("--keep", action="store_true", help="keep the work folder (logs)")
    parser.add_argument("--output", default=str(REPO / "benchmarks/results/study_load.json"))
    args = parser.parse_args(argv)
    if args.quick:
        args.participants, args.duration, args.ramp = 40, 20.0, 3.0
    results = []
    load_at_start = [round(v, 2) for v in os.getloadavg()]
    counts = [int(n) for n in args.sweep.split(",") if n] or [args.participants]
    for label in args.databases.split(","):
        for participants in counts:
            args.participants = participants
            if label in ("sqlite", "sqlite-wal", "sqlite-rollback"):  # sqlite-wal = sqlite now
                results.append(run_one(label, "sqlite:///placeholder", args))
            elif label == "postgresql" and args.postgres:
                url = _postgres_database(args.postgres, "errp_bench")
                if url is None:
                    continue
                try:
                    results.append(run_one("postgresql", url, args))
                finally:
                    _postgres_database(args.postgres, "errp_bench", drop_only=True)
    for result in results:
        batches = result["server_ms"].get("records", {})
        client = result["client_ms"].get("records", {})
        steady = result["records_steady_server_ms"]
        print(
            f"   {result['database']} x{result['participants']} "
            f"({result['web_workers']} web): {result['moves_in_database']} moves stored, "
            f"lost {result['lost']}, duplicated {result['duplicated_in_database']}, "
            f"unacknowledged {result['unacknowledged']}; batches: server p99 "
            f"{batches.get('p99')} ms (after the arrivals {steady.get('p99')} ms), client p99 "
            f"{client.get('p99')} ms, {result['requests_per_s']} requests/s "
            f"({result['records_requests_per_s']} records/s), late moves "
            f"{result['moves_late_by_the_load_generator']}, load generator CPU "
            f"{result['load_generator_cpu_share']:.0%}, web CPU {result['web_cpu_share']:.0%} "
            f"({result['web_cpu_ms_per_request']} ms a request), database CPU "
            f"{result['database_cpu_share'] or 0:.0%}, machine busy "
            f"{result['machine_busy_share']:.0%} (stolen by the host "
            f"{result['machine_steal_share']:.0%})"
        )
    output = {
        "benchmark": "study_load",
        "quick": args.quick,
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_at_start": load_at_start,
            "load_average_at_end": [round(v, 2) for v in os.getloadavg()],
            "python": sys.version.split()[0],
        },
        "note": "client_ms = round trip seen by the asyncio clients on loopback; server_ms = "
        "the server's time per request from the API's Server-Timing header (waiting at the "
        "database gate included). records_steady_* = batches after every participant had "
        "arrived (the first ramp + 20 s hold the burst of 200 consents). Load generator, "
        "Daphne and the database share the same machine, with other work on it (see the load "
        "averages). *_cpu_share = CPU seconds per second of the run per core: the load "
        "generator, the web processes, PostgreSQL's server processes (a lower bound: "
        "backends that ended during the run are missed); machine_busy_share = every core's "
        "non-idle time, machine_steal_share = the part of it the virtual machine's host "
        "took.",
        "results": results,
    }
    path = Path(args.output)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(output, indent=2) + "\n")
    print(f"   wrote {path}")
    ok = all(
        r["lost"] == 0 and r["duplicated_in_database"] == 0 and r["unacknowledged"] == 0
        for r in results
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
