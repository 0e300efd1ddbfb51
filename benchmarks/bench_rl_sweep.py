"""RL sweep wall time as a platform job with 1 and 2 Celery workers.

The same small sweep (two methods x several seeds on the Maze) runs three ways in one run:

- **reference**: :func:`rl.sweep.run_sweep` in this process (``workers=1``: one batched
  computation per chunk, no queue, no database);
- **1 worker** and **2 workers**: an ``rl`` job on the platform (real Redis on a free loopback
  port, real ``celery -A config worker`` processes with concurrency 1 started by this script,
  a fresh SQLite database, or ``--database-url``): the job fans out into parts on the ``rl``
  queue and the last part gathers them; the wall time is from ``job_create`` until the job
  is finished, as a user waits for it.

Every worker and the reference run at the niceness of this script (run it under
``nice -n 10`` on a shared machine); the load average before and after each measurement is in
the JSON, with the CPU count, since the speed-up of a second worker can be no better than
what free cores allow.

    nice -n 10 .venv/bin/python benchmarks/bench_rl_sweep.py [--seeds 8] [--episodes 40]

Writes ``benchmarks/results/rl_sweep.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform as _stdlib_platform
import sys
import tempfile
import time
from pathlib import Path

from errp.paths import put_on_path

REPO = Path(__file__).resolve().parents[1]
put_on_path()  # the Django apps (platform/) importable
RESULTS = REPO / "benchmarks" / "results" / "rl_sweep.json"
logger = logging.getLogger("bench_rl_sweep")


def sweep_settings(n_seeds: int, max_episodes: int) -> list[dict]:
    """The sweep: no feedback and full access with a label-flip oracle (p = 0.9)."""
    from rl.settings import FeedbackSettings, Settings

    seeds = tuple(range(n_seeds))
    base = Settings(seeds=seeds, max_episodes=max_episodes, stop_at_complete=False)
    return [
        base.replace(method="no_feedback").to_dict(),
        base.replace(
            method="full_access", feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.9)
        ).to_dict(),
    ]


def _load() -> dict:
    one, five, fifteen = os.getloadavg()
    return {"1min": round(one, 2), "5min": round(five, 2), "15min": round(fifteen, 2)}


def _reference(experiments: list[dict]) -> dict:
    import numpy as np

    from rl.settings import Settings
    from rl.sweep import run_sweep

    before = _load()
    started = time.perf_counter()
    results = run_sweep([Settings.from_dict(e) for e in experiments], 1, show_progress=False)
    wall = time.perf_counter() - started
    return {
        "wall_s": round(wall, 2),
        "load_before": before,
        "load_after": _load(),
        "episodes": sum(len(run.returns) for r in results for run in r.runs),
        "complete_episodes": [[run.complete_episode for run in r.runs] for r in results],
        "queries": [[run.queries for run in r.runs] for r in results],
        "success_rate_mean": [
            np.round(r.curves()["success_rate"].mean(axis=0), 4).tolist() for r in results
        ],
    }


def _platform_run(
    experiments: list[dict], n_workers: int, env: dict, var: Path, parts: int | None = None
) -> dict:
    from errp.processes import worker_process
    from jobs.services import job_create

    workers = []
    try:
        for index in range(n_workers):
            workers.append(
                worker_process(
                    var / f"workers-{n_workers}-{parts}" / str(index), env,
                    name=f"bench{n_workers}p{parts or 0}w{index}", queues="rl,default",
                ).start(timeout=120)
            )  # fmt: skip
        before = _load()
        started = time.perf_counter()
        settings = {"experiments": experiments, **({"parts": parts} if parts else {})}
        job = job_create(kind="rl", settings=settings)
        last = ""
        while True:
            job.refresh_from_db()
            if job.finished:
                break
            if job.message != last:
                logger.info(
                    "%d worker(s): %s (%.0f %%)", n_workers, job.message, 100 * job.progress
                )
                last = job.message
            time.sleep(0.2)
        wall = time.perf_counter() - started
        if job.status != "succeeded":
            raise RuntimeError(f"the job {job.status}: {job.error}")
        parts = list(job.children.all())
        return {
            "wall_s": round(wall, 2),
            "parts": len(parts),
            "processes_used": len({p.worker for p in parts}),
            "load_before": before,
            "load_after": _load(),
            "complete_episodes": [e["complete_episodes"] for e in job.result["experiments"]],
            "queries": [e["queries"] for e in job.result["experiments"]],
            "success_rate_mean": [e["success_rate_mean"] for e in job.result["experiments"]],
            "job_status": job.status,
            "parts_status": sorted({p.status for p in parts}),
            "queue": job.queue,
            "job_id": job.pk,
        }
    finally:
        for worker in workers:
            worker.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8, help="seeds per method (default 8)")
    parser.add_argument("--episodes", type=int, default=40, help="episodes per run (default 40)")
    parser.add_argument(
        "--database-url", default="", help="database of the platform (default: a fresh SQLite)"
    )
    parser.add_argument("--out", type=Path, default=RESULTS, help="JSON output")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")

    var = Path(tempfile.mkdtemp(prefix="errp-bench-rl-sweep-"))
    from errp.processes import free_port, platform_env, redis_process

    port = free_port()
    redis_url = f"redis://127.0.0.1:{port}/0"
    database_url = args.database_url or f"sqlite:///{var / 'bench.sqlite3'}"
    os.environ.update(
        {
            "ERRP_VAR_DIR": str(var),
            "REDIS_URL": redis_url,
            "DATABASE_URL": database_url,
            "DJANGO_SETTINGS_MODULE": "config.settings",
        }
    )
    redis = redis_process(port, var / "redis").start(timeout=20)
    try:
        import django
        from django.core.management import call_command

        django.setup()
        call_command("migrate", verbosity=0)
        env = platform_env({"REDIS_URL": redis_url, "DATABASE_URL": database_url})
        experiments = sweep_settings(args.seeds, args.episodes)
        runs = args.seeds * len(experiments)
        logger.info("sweep: %d experiments x %d seeds x %d episodes", 2, args.seeds, args.episodes)
        logger.info("reference: rl.sweep.run_sweep in this process")
        reference = _reference(experiments)
        logger.info("reference: %.1f s", reference["wall_s"])
        measured = {}
        for n in (1, 2):
            measured[f"{n}_worker{'s' if n > 1 else ''}"] = result = _platform_run(
                experiments, n, env, var
            )
            logger.info("%d worker(s): %.1f s", n, result["wall_s"])
        for n in (1, 2):  # as many parts as workers: the batching of run_sweep kept
            measured[f"{n}_worker{'s' if n > 1 else ''}_{n}_part{'s' if n > 1 else ''}"] = (
                result
            ) = _platform_run(experiments, n, env, var, parts=n)
            logger.info("%d worker(s), %d part(s): %.1f s", n, n, result["wall_s"])
    finally:
        redis.stop()
    one, two = measured["1_worker"], measured["2_workers"]
    data = {
        "benchmark": "rl_sweep",
        "what": "wall time of an RL sweep run as a platform 'rl' job (fan-out into parts on the "
        "rl queue, gathered at the end) with 1 and 2 Celery workers (concurrency 1 each), "
        "beside rl.sweep.run_sweep in one process",
        "command": "nice -n 10 .venv/bin/python benchmarks/bench_rl_sweep.py "
        f"--seeds {args.seeds} --episodes {args.episodes}",
        "sweep": {
            "methods": ["no_feedback", "full_access (flip oracle p=0.9)"],
            "seeds": args.seeds,
            "episodes_per_run": args.episodes,
            "runs": runs,
            "game": "maze (10x10, 200-step episodes)",
        },
        "figures": {
            "reference_run_sweep_1_process_s": reference["wall_s"],
            "celery_1_worker_s": one["wall_s"],
            "celery_2_workers_s": two["wall_s"],
            "speed_up_2_vs_1_workers": round(one["wall_s"] / two["wall_s"], 3),
            "overhead_1_worker_vs_reference": round(one["wall_s"] / reference["wall_s"], 3),
            "celery_1_worker_1_part_s": measured["1_worker_1_part"]["wall_s"],
            "celery_2_workers_2_parts_s": measured["2_workers_2_parts"]["wall_s"],
            "speed_up_2_vs_1_workers_parts_matched": round(
                measured["1_worker_1_part"]["wall_s"] / measured["2_workers_2_parts"]["wall_s"], 3
            ),
        },
        "parts_note": "the rl job splits a sweep into settings.parts parts (default 8, "
        "jobs.kinds.rl.RL_CHUNKS), each one batched computation; the first pair uses the "
        "default, the second as many parts as workers",
        "same_runs_everywhere": all(
            entry[key] == reference[key]
            for entry in measured.values()
            for key in ("complete_episodes", "queries", "success_rate_mean")
        ),
        "same_runs_note": "every measurement's runs give the same complete episodes, queries "
        "and mean success-rate curves as the reference (the split into parts does not "
        "change a run)",
        "reference": reference,
        "celery": measured,
        "machine": {
            "cpus": os.cpu_count(),
            "cpus_usable": len(os.sched_getaffinity(0)),
            "niceness": os.nice(0),
            "python": sys.version.split()[0],
            "system": _stdlib_platform.system(),
            "database": database_url.split(":", 1)[0],
            "note": "2 cores shared with other engineers' work while measured: see the load "
            "averages before/after each measurement",
        },
        "measured_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(json.dumps(data["figures"], indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
