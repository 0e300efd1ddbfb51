"""The pre-registered calibration of the authors' protocol, beside their published runs.

    .venv/bin/python scripts/authors_calibration.py --out runs/authors-calibration
    .venv/bin/python scripts/authors_calibration.py --out DIR --from-json runs.json   # re-report

Runs :func:`rl.reproduce.authors_calibration_experiments` (20 seeds x no feedback and full
access with the flip oracle at p = 0.5, 0.6, 0.7, 0.8, 0.9, cap 1000; ~1 hour on 2 cores) with
:func:`rl.sweep.run_sweep`, saves every run (``runs.json``) and writes the report of
:mod:`rl.report` (``report.md``, ``results.json``, the figure ``fig_calibration``: medians with
95 % intervals, ours beside theirs). ``--from-json`` re-reports saved runs without training.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--from-json", default=None, help="saved runs.json to re-report")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    args = parser.parse_args()

    from rl.report import write_report
    from rl.reproduce import authors_calibration_experiments
    from rl.result import Result
    from rl.sweep import run_sweep

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if args.from_json:
        saved = json.loads(Path(args.from_json).read_text())
        results = [Result.from_dict(r) for r in saved["results"]]
        wall = saved.get("wall_s")
    else:
        results = run_sweep(
            authors_calibration_experiments(), args.workers, description="calibration"
        )
        wall = time.perf_counter() - started
        (out / "runs.json").write_text(
            json.dumps({"wall_s": wall, "results": [r.to_dict() for r in results]})
        )
    write_report(
        out,
        results,
        {"available": False, "reason": "not part of the calibration"},
        {"plan": {"calibration_of": "authors"}, "timings_s": {"rl": wall or 0.0}},
    )
    print(f"wrote {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
