"""Wall time of ``errp reproduce --quick`` on the authors' protocol, against its budget.

The issue that made the authors' protocol the default asks the quick reproduction to take at
most 10 minutes on 2 cores. This runs ``errp reproduce --quick --protocol authors`` as a user
does (a fresh output folder, a new process), reads the stage timings it writes, and prints
them beside the budget and, with ``--reference-protocol errp-lab``, beside the same command
on ErrP Lab's own protocol in the same run. The load average before and after each run is
written with the figures: on a shared machine a run is only as fast as the free cores allow.

    .venv/bin/python benchmarks/bench_reproduce_quick.py [--reference-protocol errp-lab]

Writes ``benchmarks/results/reproduce_quick.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "reproduce_quick.json"
BUDGET_S = 600.0
"""The quick reproduction's budget on 2 cores (10 minutes)."""
logger = logging.getLogger("bench_reproduce_quick")


def speedup_intervals(results: dict) -> dict:
    """``{method: [low, high]}`` of every method's ``speedup_vs_no_feedback`` in a
    reproduction's ``results.json`` (None where a method has none)."""
    out = {}
    entries = dict(results.get("rl", {}).get("maze", {}))
    entries.update({f"oracle {k}": v for k, v in results.get("oracle_shaping", {}).items()})
    for label, entry in entries.items():
        if label == "no_feedback":
            continue
        sp = entry.get("speedup_vs_no_feedback")
        out[label] = [sp.get("low"), sp.get("high")] if sp else None
    return out


def run_quick(protocol: str, seed_list: str | None = None, keep: Path | None = None) -> dict:
    """``errp reproduce --quick --protocol PROTOCOL [--seed-list ...]`` in a new process; its
    wall time, the stage timings of its ``results.json`` and every method's speed-up
    interval. With ``keep``, the reproduction's folder is moved there afterwards (replacing
    it), so the committed output is the timed run's."""
    out = Path(tempfile.mkdtemp(prefix=f"errp-bench-quick-{protocol}-"))
    load_before = os.getloadavg()[0]
    started = time.perf_counter()
    extra = ["--seed-list", seed_list] if seed_list else []
    subprocess.run(
        [sys.executable, "-m", "errp.cli", "reproduce", "--quick", "--protocol", protocol,
         "--out", str(out), *extra],
        cwd=REPO, check=True, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    wall = time.perf_counter() - started
    results = json.loads((out / "results.json").read_text())
    meta = results["meta"]
    intervals = speedup_intervals(results)
    if keep is not None:
        shutil.rmtree(keep, ignore_errors=True)
        shutil.move(str(out), str(keep))
    else:
        shutil.rmtree(out, ignore_errors=True)
    return {
        "seed_list": seed_list,
        "speedup_intervals": intervals,
        "every_method_has_a_speedup_interval": bool(intervals)
        and all(v is not None for v in intervals.values()),
        "protocol": protocol,
        "wall_s": round(wall, 1),
        "stages_s": {k: round(v, 1) for k, v in meta.get("timings_s", {}).items()},
        "workers": meta.get("workers"),
        "load_before": round(load_before, 2),
        "load_after": round(os.getloadavg()[0], 2),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--reference-protocol",
        choices=["errp-lab"],
        default=None,
        help="also time the quick reproduction of this protocol in the same run",
    )
    parser.add_argument("--seed-list", default=None, help="passed to errp reproduce")
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument(
        "--keep",
        type=Path,
        default=None,
        help="move the authors' protocol's reproduction folder here (e.g. rl/results/authors-quick)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    runs = [run_quick("authors", args.seed_list, args.keep)]
    if args.reference_protocol:
        runs.append(run_quick(args.reference_protocol))
    logger.info("%-10s %8s %8s  %s", "protocol", "wall s", "budget", "stages (s)")
    for row in runs:
        logger.info(
            "%-10s %8.1f %8.0f  %s",
            row["protocol"], row["wall_s"], BUDGET_S,
            ", ".join(f"{k} {v}" for k, v in row["stages_s"].items()),
        )  # fmt: skip
    out = {
        "benchmark": "reproduce_quick",
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
        "budget_s": BUDGET_S,
        "within_budget": runs[0]["wall_s"] <= BUDGET_S,
        "runs": runs,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=2) + "\n")
    logger.info("wrote %s", args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
