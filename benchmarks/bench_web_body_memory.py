"""Peak memory of a web process per request body, beside stock Daphne in the same run.

Each case starts a fresh web process (so its peak resident memory, ``VmHWM``, belongs to
that case alone) on a private SQLite platform and a private Redis, sends one multipart POST
generated on the fly (the benchmark holds 64 KiB of it at a time), and prints the growth of
the process's peak over its idle size, with the answer's status and the wall time:

- ``made_up_token``: ``Authorization: Token junk`` and ``--size-mb`` of body (refused 401
  before the body is read: ``core.body_limits``);
- ``rig_upload``: a real rig token and the same body (streamed to the application, spooled
  to disk by Django; the view then refuses the file as not a recording);
- reference, ``stock_daphne_*``: the same two requests to plain ``python -m daphne`` serving
  the same application with ``--reference-mb`` of body (Twisted buffers the whole body and
  parses multipart in memory before the application runs: what ``errp.web_server`` removed).

    .venv/bin/python benchmarks/bench_web_body_memory.py [--size-mb 200] [--reference-mb 20]

Writes ``benchmarks/results/web_body_memory.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from errp.paths import put_on_path

REPO = Path(__file__).resolve().parents[1]
put_on_path()  # the Django apps (platform/) importable
RESULTS = REPO / "benchmarks" / "results" / "web_body_memory.json"
MB = 1000**2


def _platform(var: Path) -> tuple[dict, str]:
    """A migrated SQLite platform in ``var``; returns the environment and a rig token."""
    from errp.processes import platform_env

    env = platform_env(
        {"ERRP_VAR_DIR": str(var), "DATABASE_URL": f"sqlite:///{var / 'db.sqlite3'}"}
    )
    manage = [sys.executable, str(REPO / "manage.py")]
    subprocess.run([*manage, "migrate", "--noinput"], env=env, check=True, capture_output=True)
    code = (
        "from recordings.services import rig_create_token;"
        "print(rig_create_token(name='bench-rig')[1])"
    )
    token = (
        subprocess.run(
            [*manage, "shell", "-c", code], env=env, check=True, capture_output=True, text=True
        )
        .stdout.strip()
        .splitlines()[-1]
    )  # after whatever the start-up logs
    return env, token


def _case(env, run_dir: Path, *, stock: bool, token: str, size: int) -> dict:
    from errp.processes import PLATFORM_DIR, ManagedProcess, free_port, port_is_open, web_process
    from tests.hostile.http_raw import (
        head,
        multipart_body,
        multipart_length,
        peak_rss_mb,
        rss_mb,
        send,
    )

    port = free_port()
    if stock:
        argv = [sys.executable, "-m", "daphne", "-b", "127.0.0.1", "-p", str(port),
                "config.asgi:application"]  # fmt: skip
        process = ManagedProcess("stock-daphne", argv, run_dir, env=env, cwd=PLATFORM_DIR)
        process.ready = lambda: port_is_open(port)
    else:
        process = web_process(port, run_dir, env)
    process.start(timeout=60)
    try:
        idle = rss_mb(process.pid)
        started = time.perf_counter()
        answer = send(
            port,
            head("POST", "/api/recordings/", {
                "Authorization": f"Token {token}",
                "Content-Type": "multipart/form-data; boundary=errpbound",
            }, length=multipart_length(size)),
            multipart_body(size),
            timeout=600,
        )  # fmt: skip
        seconds = time.perf_counter() - started
        peak = peak_rss_mb(process.pid)
    finally:
        process.stop()
    return {
        "body_mb": round(size / MB, 1),
        "status": answer.status,
        "error": answer.json().get("error") if answer.body.startswith(b"{") else None,
        "idle_rss_mb": round(idle, 1),
        "peak_growth_mb": round(peak - idle, 1),
        "growth_per_body_byte": round((peak - idle) / (size / MB), 3),
        "seconds": round(seconds, 2),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-mb", type=float, default=200)
    parser.add_argument("--reference-mb", type=float, default=20)
    args = parser.parse_args(argv)
    from errp.processes import free_port, redis_process

    with tempfile.TemporaryDirectory(prefix="bench-web-body-") as folder:
        var = Path(folder)
        redis_port = free_port()
        redis = redis_process(redis_port, var).start(timeout=20)
        try:
            env, rig = _platform(var)
            env["REDIS_URL"] = f"redis://127.0.0.1:{redis_port}/0"
            size, reference = int(args.size_mb * MB), int(args.reference_mb * MB)
            cases = {
                "made_up_token": _case(env, var, stock=False, token="junk", size=size),
                "rig_upload": _case(env, var, stock=False, token=rig, size=size),
                "stock_daphne_made_up_token": _case(
                    env, var, stock=True, token="junk", size=reference
                ),
                "stock_daphne_rig_upload": _case(env, var, stock=True, token=rig, size=reference),
            }
        finally:
            redis.stop()
    print(f"{'case':28} {'body MB':>8} {'status':>6} {'peak +MB':>9} {'MB/MB':>6} {'s':>6}")
    for name, case in cases.items():
        print(
            f"{name:28} {case['body_mb']:8.1f} {case['status']:6d} {case['peak_growth_mb']:9.1f}"
            f" {case['growth_per_body_byte']:6.2f} {case['seconds']:6.2f}"
        )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({"cases": cases, "limit_mb": 150}, indent=2) + "\n")
    print(f"wrote {RESULTS.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
