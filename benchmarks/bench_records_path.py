"""Server CPU per participant request, in process: the records batch and the three requests
that admit someone (entry page, consent, the session's state), beside a reference revision.

``records_first`` is each person's first batch (the web process decodes the session's plan
once, then keeps it); ``records`` the batches after it. Each request goes through the ASGI
application the web server runs (``config.asgi``: the participant API's handler, Django's
for the pages) on a fresh database, SQLite and PostgreSQL (with its pool, as a web process
has it); no HTTP server, so the figures are the application's own cost, which the load
benchmark (``bench_study_load.py``) then multiplies. CPU is this process's
``time.process_time()`` (its threads included); on PostgreSQL the server's own CPU per
request is measured beside it (``db_cpu_ms``: the run time, from ``/proc/PID/schedstat``, of
the server processes serving the benchmark's database plus the WAL writer, which flushes
their commits), so the two together are what one request costs the machine. Wall time is
printed beside both, and, as the database's floor, its CPU for a bare transaction of 10
inserts into a plain table (``postgresql_bare_transaction_db_cpu_ms``).

The reference is the same measurement of another git revision of this checkout (default: the
last revision before the records path's plain statements), run from a temporary
``git worktree`` in a subprocess in the same run, on the same machine and database.

    .venv/bin/python benchmarks/bench_records_path.py [--participants 20] [--rounds 10]
        [--reference REV | --reference ''] [--databases sqlite,postgresql]

Writes ``benchmarks/results/records_path.json``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import parse_qs, urlencode, urlsplit

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "records_path.json"
REFERENCE = "bc02dc4"
"""The revision before the records path's plain statements (the ORM's lookups and inserts)."""
MOVES_PER_BATCH = 10
logger = logging.getLogger("bench_records_path")


def _postgres_cpu_ns(database: str) -> int:
    """Run time so far (ns) of the PostgreSQL processes serving ``database`` on this machine,
    and of its WAL writer; 0 where there are none (SQLite, a remote server)."""
    total = 0
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            words = (proc / "cmdline").read_bytes().replace(b"\0", b" ").split()
            if not words or not words[0].startswith(b"postgres"):
                continue
            if f" {database} ".encode() in b" ".join(words) + b" " or b"walwriter" in words:
                total += int((proc / "schedstat").read_text().split()[0])
        except (OSError, ValueError, IndexError):  # gone meanwhile
            continue
    return total


def measure(database_url: str, participants: int, rounds: int) -> dict:
    """Run in a process of its own (Django is set up once per database): admit
    ``participants`` people, then send ``rounds`` batches of 10 moves each; returns the CPU
    and wall milliseconds per request of each kind (mean)."""
    sys.path[:0] = [str(Path.cwd() / "platform"), str(Path.cwd())]
    work = Path(tempfile.mkdtemp(prefix="errp-bench-records-"))
    os.environ.update(
        {
            "DATABASE_URL": database_url or f"sqlite:///{work / 'db.sqlite3'}",
            "ERRP_VAR_DIR": str(work),
            "ERRP_STUDY_ENTRY_RATE": "1000000/60",
            "DJANGO_SETTINGS_MODULE": "config.settings",
            "ERRP_LOG_LEVEL": "WARNING",
            "ERRP_WEB_NAME": "bench",  # configured as a web process: PostgreSQL's pool
        }
    )
    os.environ.pop("DJANGO_DEBUG", None)
    import django

    django.setup()
    from django.core.management import call_command

    call_command("migrate", verbosity=0)
    from studies.models import Study

    Study.objects.filter(slug="load").delete()
    Study.objects.create(
        slug="load", title="Load", intervals_s=[0.5], trials_per_instance=5,
        max_moves_per_trial=48, practice_moves=0,
    )  # fmt: skip
    from config.asgi import application

    loop = asyncio.new_event_loop()
    cpu = {"entry": [], "consent": [], "session": [], "records_first": [], "records": []}
    wall = {kind: [] for kind in cpu}
    database = urlsplit(database_url).path.lstrip("/") if database_url else ""
    db_cpu: dict = {kind: [] for kind in cpu}

    def timed(kind, method, path, *, headers=(), body=b""):
        started_db = _postgres_cpu_ns(database) if database else 0
        started_cpu, started = time.process_time(), time.perf_counter()
        response = loop.run_until_complete(_asgi(application, method, path, headers, body))
        if kind:
            cpu[kind].append(time.process_time() - started_cpu)
            wall[kind].append(time.perf_counter() - started)
            if database:
                db_cpu[kind].append((_postgres_cpu_ns(database) - started_db) / 1e9)
        return response

    timed(None, "GET", "/study/load/?PROLIFIC_PID=warmup000x&STUDY_ID=b&SESSION_ID=s")
    people = []
    form = [(b"content-type", b"application/x-www-form-urlencoded"),
            (b"origin", b"http://127.0.0.1"), (b"sec-fetch-site", b"same-origin")]  # fmt: skip
    for index in range(participants):
        query = urlencode(
            {"PROLIFIC_PID": f"bench{index:05d}x", "STUDY_ID": "b", "SESSION_ID": "s"}
        )
        _, _, page = timed("entry", "GET", f"/study/load/?{query}")
        blob = re.search(rb'name="entry" value="([^"]+)"', page).group(1).decode()
        status, headers, _ = timed(
            "consent", "POST", "/study/load/consent/", headers=form,
            body=urlencode({"entry": blob, "decision": "accept"}).encode(),
        )  # fmt: skip
        if status != 303:
            raise RuntimeError(f"consent answered {status}")
        token = parse_qs(urlsplit(headers["location"]).fragment)["t"][0]
        bearer = [(b"authorization", f"Bearer {token}".encode())]
        _, _, state = timed("session", "GET", "/study/load/api/session?resume=1", headers=bearer)
        state = json.loads(state)
        units = [
            (i, t, m)
            for i, instance in enumerate(state["plan"]["instances"])
            for t, moves in enumerate(instance["trials"])
            for m in range(len(moves))
        ]
        people.append((bearer, units))
    for batch in range(1, rounds + 1):
        for bearer, units in people:
            records = []
            for k in range(MOVES_PER_BATCH):
                position = (batch - 1) * MOVES_PER_BATCH + k
                instance, trial, move = units[position % len(units)]
                onset = 1000.0 + 500.0 * position
                records.append(
                    {"type": "move", "seq": position + 1, "phase": "main", "instance": instance,
                     "trial": trial, "move": move, "onset": onset, "scheduled": onset - 0.3,
                     "origin": 1.7e12, "response": "correct", "response_ts": onset + 300.0,
                     "extra_presses": 0, "interrupted": False}
                )  # fmt: skip
            status, _, answer = timed(
                "records" if batch > 1 else "records_first",  # first: the plan is decoded
                "POST", "/study/load/api/records",
                headers=[*bearer, (b"content-type", b"application/json")],
                body=json.dumps({"batch": batch, "records": records}).encode(),
            )  # fmt: skip
            if status != 200:
                raise RuntimeError(f"records answered {status}: {answer[:200]}")
    loop.close()
    shutil.rmtree(work, ignore_errors=True)
    return {
        kind: {
            "n": len(cpu[kind]),
            "cpu_ms": round(1000 * statistics.fmean(cpu[kind]), 2),
            "wall_ms": round(1000 * statistics.fmean(wall[kind]), 2),
            **(
                {"db_cpu_ms": round(1000 * statistics.fmean(db_cpu[kind]), 2)}
                if db_cpu[kind]
                else {}
            ),
        }
        for kind in cpu
    }


async def _asgi(application, method: str, path: str, headers, body: bytes):
    """One HTTP request through the ASGI ``application``: ``(status, headers, body)``."""
    path, _, query = path.partition("?")
    scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": method,
        "scheme": "http", "path": path, "raw_path": path.encode(), "root_path": "",
        "query_string": query.encode(), "client": ("127.0.0.1", 40000),
        "server": ("127.0.0.1", 8000),
        "headers": [(b"host", b"127.0.0.1"), (b"content-length", str(len(body)).encode()),
                    *headers],
    }  # fmt: skip
    messages = [{"type": "http.request", "body": body, "more_body": False}]
    sent = []

    async def receive():
        if messages:
            return messages.pop(0)
        await asyncio.Event().wait()  # no disconnect while the app works

    async def send(message):
        sent.append(message)

    await application(scope, receive, send)
    start = sent[0]
    reply = {name.decode().lower(): value.decode() for name, value in start["headers"]}
    return start["status"], reply, b"".join(m.get("body", b"") for m in sent[1:])


def bare_transaction_cpu_ms(database_url: str, rounds: int = 500) -> float:
    """PostgreSQL's CPU (ms, same accounting as ``db_cpu_ms``) for the least a batch could
    cost it: one transaction inserting 10 rows of 3 columns into a plain table with one
    unique index, through psycopg's ``executemany``. The floor beside the records path."""
    import psycopg

    database = urlsplit(database_url).path.lstrip("/")
    with psycopg.connect(database_url) as connection:
        connection.execute(
            "CREATE TABLE bare (id bigserial PRIMARY KEY, s int, seq int, x float8, UNIQUE (s, seq))"
        )
        connection.commit()

        def batch(k: int) -> None:
            with connection.cursor() as cursor:
                cursor.executemany(
                    "INSERT INTO bare (s, seq, x) VALUES (%s, %s, %s)",
                    [(1, 10 * k + i, 0.5) for i in range(MOVES_PER_BATCH)],
                )
            connection.commit()

        for k in range(20):  # warm-up
            batch(k)
        started = _postgres_cpu_ns(database)
        for k in range(20, 20 + rounds):
            batch(k)
        return (_postgres_cpu_ns(database) - started) / rounds / 1e6


def _postgres_database(admin_url: str, name: str, *, drop: bool = False) -> str | None:
    import psycopg

    try:
        connection = psycopg.connect(admin_url, autocommit=True, connect_timeout=3)
    except Exception as error:  # noqa: BLE001 - no PostgreSQL here: skip it
        logger.warning("no PostgreSQL at %s (%s): skipped", admin_url, error)
        return None
    with connection:
        connection.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        if not drop:
            connection.execute(f'CREATE DATABASE "{name}"')
    return f"{admin_url.rsplit('/', 1)[0]}/{name}"


def _run_child(tree: Path, database_url: str, args) -> dict:
    """:func:`measure` in a new interpreter whose working directory is ``tree``."""
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); import bench_records_path as b; "
        "print(json.dumps(b.measure(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(REPO / "benchmarks"), database_url,
         str(args.participants), str(args.rounds)],
        cwd=tree, check=True, capture_output=True, text=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


@contextlib.contextmanager
def _worktree(revision: str):
    folder = Path(tempfile.mkdtemp(prefix="errp-bench-reference-")) / "tree"
    subprocess.run(
        ["git", "-C", str(REPO), "worktree", "add", "--detach", str(folder), revision],
        check=True, capture_output=True,
    )  # fmt: skip
    try:
        yield folder
    finally:
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "remove", "--force", str(folder)],
            check=False, capture_output=True,
        )  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--participants", type=int, default=20, help="people admitted")
    parser.add_argument("--rounds", type=int, default=10, help="batches each person sends")
    parser.add_argument("--databases", default="sqlite,postgresql")
    parser.add_argument("--postgres", default="postgresql://127.0.0.1:5432/postgres")
    parser.add_argument(
        "--reference", default=REFERENCE, help="git revision measured beside ('' skips it)"
    )
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    trees = {"this checkout": contextlib.nullcontext(REPO)}
    if args.reference:
        trees[f"reference {args.reference}"] = _worktree(args.reference)
    results = []
    floor = None
    if "postgresql" in args.databases.split(","):
        url = _postgres_database(args.postgres, "errp_bench_bare")
        if url is not None:
            floor = round(bare_transaction_cpu_ms(url), 2)
            _postgres_database(args.postgres, "errp_bench_bare", drop=True)
            logger.info("postgresql bare 10-row insert transaction: %.2f ms database CPU", floor)
    with contextlib.ExitStack() as stack:
        opened = {label: stack.enter_context(tree) for label, tree in trees.items()}
        for database in args.databases.split(","):
            for label, tree in opened.items():
                url = ""
                if database == "postgresql":
                    url = _postgres_database(args.postgres, "errp_bench_records")
                    if url is None:
                        continue
                figures = _run_child(tree, url, args)
                if url:
                    _postgres_database(args.postgres, "errp_bench_records", drop=True)
                results.append({"database": database, "code": label, **figures})
                logger.info(
                    "%-10s %-22s %s",
                    database,
                    label,
                    "  ".join(
                        f"{k} {v['cpu_ms']:6.2f} ms CPU"
                        + (f" (+{v['db_cpu_ms']:.2f} database)" if "db_cpu_ms" in v else "")
                        for k, v in figures.items()
                    ),
                )
    out = {
        "benchmark": "records_path",
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
        "participants": args.participants,
        "rounds": args.rounds,
        "moves_per_batch": MOVES_PER_BATCH,
        "note": "ms per request, mean: CPU of the Django process (time.process_time), on "
        "PostgreSQL the server's CPU for the same request (db_cpu_ms: its backends for this "
        "database and the WAL writer, /proc schedstat), and wall time, through the ASGI "
        "application (config.asgi), no HTTP server; the reference is the same code path at "
        "another git revision, measured in the same run.",
        "results": results,
        "postgresql_bare_transaction_db_cpu_ms": floor,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=2) + "\n")
    logger.info("wrote %s", args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
