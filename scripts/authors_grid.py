"""The pre-registered shaping grid of the authors' protocol, run in stages, checkpointed.

    .venv/bin/python scripts/authors_grid.py --out runs/authors-grid            # every stage
    .venv/bin/python scripts/authors_grid.py --out DIR --stages primary robust  # some
    .venv/bin/python scripts/authors_grid.py --out DIR --report-only            # re-report

The grid (its first round) is :data:`rl.reproduce.AUTHORS_FULL_PLAN`'s shaping part (seeds 0-9 x S01-S05,
K = 10 and 20, cap 1000), the experiments of :func:`rl.reproduce.authors_shaping_experiments`
plus no feedback on the same seeds. It costs several CPU hours on 2 cores, mostly the
Algorithm 2 runs that never complete and train to the cap, so it runs in the stages of
:data:`STAGES`, in that order (fixed before any stage ran, 17 Dec 2026), and saves every
finished stage in ``DIR/runs-<stage>.json``. A stage already saved is not run again; the report
(``report.md``, ``results.json``, figures, through :func:`rl.report.write_report`) covers every
stage saved so far, and says which stages are missing. Nothing in a stage depends on another.
The stage ``label_noise`` is the second round, pre-registered after the first had run
(:func:`rl.reproduce.authors_label_noise_experiments`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

STAGES = {
    "primary": ("no_feedback", "full_access", "advantage"),
    "robust": ("robust",),
    "ablations": ("simple", "no_baseline", "no_beta"),
    "oracle": ("oracle",),
    "label_noise": ("label_noise",),
}
"""Stage -> the methods it runs. ``primary``: the headline comparison (no feedback, full
access, the primary variant at K = 10 and 20 and with coverage selection); ``robust``:
Algorithm 2 as printed at K = 10 and 20; ``ablations``: simple / no-baseline / no-beta at K = 20
for the robustness subjects; ``oracle``: robust and the primary variant from the flip oracle
at p = 0.8. ``label_noise``: the second pre-registered round, added after the four stages
above had run (:func:`rl.reproduce.authors_label_noise_experiments`, where its reason and
decision rule are written), not part of the first round."""


def stage_experiments(stage: str):
    """The settings of one stage of the pre-registered grid."""
    from rl.reproduce import AUTHORS_FULL_PLAN, ROUNDS_1_2_AGENT, authors_shaping_experiments
    from rl.settings import Settings

    plan = AUTHORS_FULL_PLAN
    seeds = tuple(range(plan.n_seeds))
    grid = authors_shaping_experiments(
        seeds=seeds,
        subjects=plan.subjects,
        robustness_subjects=plan.robustness_subjects,
        max_episodes=plan.max_episodes,
        oracle_accuracy=plan.oracle_accuracy,
        trajectory_counts=plan.trajectory_counts,
    )
    no_feedback = Settings(
        protocol="authors",
        seeds=seeds,
        max_episodes=plan.max_episodes,
        method="no_feedback",
        name="authors no feedback",
        authors=ROUNDS_1_2_AGENT,
    )
    methods = STAGES[stage]
    if stage == "label_noise":
        from rl.reproduce import authors_label_noise_experiments

        return authors_label_noise_experiments(
            seeds=seeds, subjects=plan.subjects, max_episodes=plan.max_episodes
        )
    if stage == "oracle":
        return [s for s in grid if s.feedback.kind == "flip_oracle"]
    chosen = [s for s in grid if s.method in methods and s.feedback.kind != "flip_oracle"]
    return ([no_feedback] if "no_feedback" in methods else []) + chosen


def run_stage(stage: str, out: Path, workers: int | None) -> Path:
    """Label and train one stage; save its runs as ``out/runs-<stage>.json``."""
    from rl.labels import shared_labels
    from rl.reproduce import labels_stage
    from rl.sweep import MAX_MEMBERS, default_workers, run_sweep

    settings_list = stage_experiments(stage)
    workers = workers or default_workers()
    started = time.perf_counter()
    with shared_labels(out / "labels-cache"):
        labels = labels_stage(settings_list, workers, show_progress=True)
        # One chunk per process: with the default chunk size the 210 runs of "primary" would
        # make 3 chunks for 2 processes, and the third would train alone at the end.
        runs = sum(len(s.seeds) for s in settings_list)
        results = run_sweep(
            settings_list,
            workers,
            description=f"grid: {stage}",
            max_members=max(MAX_MEMBERS, -(-runs // workers)),
        )
    path = out / f"runs-{stage}.json"
    partial = path.with_suffix(".json.partial")
    partial.write_text(
        json.dumps(
            {
                "stage": stage,
                "wall_s": time.perf_counter() - started,
                "workers": workers,
                "labels": labels,
                "results": [r.to_dict() for r in results],
            }
        )
    )
    partial.replace(path)  # a stage is saved whole or not at all
    return path


def report(out: Path) -> Path:
    """Re-report every saved stage."""
    from rl.report import write_report
    from rl.reproduce import AUTHORS_FULL_PLAN
    from rl.result import Result

    plan = AUTHORS_FULL_PLAN
    results, walls, missing, workers = [], {}, [], None
    for stage in STAGES:
        path = out / f"runs-{stage}.json"
        if not path.exists():
            missing.append(stage)
            continue
        saved = json.loads(path.read_text())
        results.extend(Result.from_dict(r) for r in saved["results"])
        walls[stage] = saved["wall_s"]
        workers = saved.get("workers", workers)
    if not results:
        raise SystemExit(f"{out}: no stage saved yet (runs-<stage>.json)")
    write_report(
        out,
        results,
        {"available": False, "reason": "not part of the shaping grid (see errp reproduce)"},
        {
            "plan": {
                "grid_of": "authors",
                "protocol": plan.protocol,
                "n_seeds": plan.n_seeds,
                "subjects": list(plan.subjects),
                "robustness_subjects": list(plan.robustness_subjects),
                "max_episodes": plan.max_episodes,
                "trajectory_counts": list(plan.trajectory_counts),
                "stages_run": list(walls),
                "stages_missing": missing,
            },
            "workers": workers,
            "timings_s": {"rl": sum(walls.values()), **{f"rl_{k}": v for k, v in walls.items()}},
        },
    )
    report_md = out / "report.md"
    text = report_md.read_text()
    note = (
        f"Pre-registered grid of the authors' protocol (`scripts/authors_grid.py`). Stages run: "
        f"{', '.join(walls) or 'none'}; not run: {', '.join(missing) or 'none'} "
        f"(each stage's methods: {'; '.join(f'{k}: {chr(44).join(v)}' for k, v in STAGES.items())}). "
        "The stage label_noise is a second pre-registered round, fixed after the other four "
        "had run (`rl.reproduce.authors_label_noise_experiments`: the primary variant with "
        "J1's label-noise model, epsilon = 0.2, on the same labels); rows `*_noise0.2`.\n\n"
    )
    title, _, rest = text.partition("\n\n")
    report_md.write_text(f"{title}\n\n{note}{rest}")
    return report_md


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Stages, in their pre-registered order: "
        + "; ".join(f"{k}: {', '.join(v)}" for k, v in STAGES.items()),
    )
    parser.add_argument("--out", required=True, help="output folder (stages saved in it)")
    parser.add_argument(
        "--stages", nargs="+", choices=list(STAGES), default=list(STAGES), help="stages to run"
    )
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    parser.add_argument("--report-only", action="store_true", help="re-report saved stages")
    args = parser.parse_args()

    import logging

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        for stage in args.stages:
            if (out / f"runs-{stage}.json").exists():
                logging.info("stage %s already saved, not run again", stage)
                continue
            logging.info("stage %s: %d experiments", stage, len(stage_experiments(stage)))
            logging.info("saved %s", run_stage(stage, out, args.workers))
            report(out)
    logging.info("wrote %s", report(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
