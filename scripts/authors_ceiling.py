"""How fast can the authors' agent complete with perfect labels? The ceiling of issue 14's goal.

    .venv/bin/python scripts/authors_ceiling.py --out rl/results/authors-ceiling
    .venv/bin/python scripts/authors_ceiling.py --out DIR --from-json DIR/runs.json  # re-report

A diagnostic, not a method and not part of the pre-registered grid (``authors_grid.py``).
Fixed on 17 Dec 2026 after the grid had run and before this script first ran; nothing in it
was chosen by looking at its own results.

The question: issue 14's goal is the primary variant at >= 3x the speed of no feedback, a
median complete episode of at most 127 / 3 = 42 on the grid's no-feedback runs. The grid's
primary_20 completes at 70 from decoded labels of accuracy ~0.83 and at 67 from the flip
oracle at p = 0.8. Is the rest of the gap label quality, or the agent and the completion rule
(32 wins in a row, then the greedy policy winning from every free cell)? With every label
right (flip oracle, p = 1.0) the labels cannot be better, so what is left is the ceiling of
the method on this agent.

:data:`CEILING_EXPERIMENTS` (the grid's seeds 0-9, cap 1000, the default settings of every
method, as in the grid):

- ``full_access`` at p = 1.0: every step the agent takes is labelled, every label right;
- the primary variant (``advantage``) at K = 20, p = 1.0: the grid's headline, every label right;
- the primary variant at K = 20 with coverage selection, p = 1.0.

Decision rule (fixed with the list): if the best of the three has its median's 95 % interval
wholly above 42, the 3x goal is out of reach for this agent and rule whatever the labels, and
the issue's note says so; otherwise label quality is (part of) the gap, and a better decoder
is the lever. Reported per condition beside the median: the first win, when 32 wins in a row
first came (``streak``), the greedy check's wait after it, and the episodes lost between the
first win and the streak (``losses``): the completion rule's floor is first win + 31 + wait.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

GRID_NO_FEEDBACK_MEDIAN = 127
"""The grid's no-feedback median (``rl/results/authors-grid``), the 3x goal's reference."""


def ceiling_experiments():
    """The three conditions above, 10 seeds each."""
    import dataclasses

    from rl.reproduce import AUTHORS_CAP
    from rl.settings import PRIMARY_METHOD, FeedbackSettings, Settings, ShapingSettings

    perfect = FeedbackSettings(kind="flip_oracle", accuracy=1.0)
    base = Settings(
        protocol="authors",
        seeds=tuple(range(10)),
        max_episodes=AUTHORS_CAP,
        shaping=ShapingSettings(),
        feedback=perfect,
    )
    return [
        base.replace(method="full_access", name="full access, perfect labels"),
        base.replace(method=PRIMARY_METHOD, n_trajectories=20, name="primary_20, perfect labels"),
        base.replace(
            method=PRIMARY_METHOD,
            n_trajectories=20,
            shaping=dataclasses.replace(base.shaping, trajectory_selection="coverage"),
            name="primary_20_coverage, perfect labels",
        ),
    ]


CEILING_EXPERIMENTS = ceiling_experiments
"""The pre-registered list (a function so that ``--help`` needs no torch)."""


def run_parts(result) -> list[dict]:
    """Per run: complete episode, first win, streak episode, check wait, losses in between."""
    from rl.report import streak_episode

    window = result.settings.success_window
    parts = []
    for r in result.runs:
        streak = streak_episode(r.successes, window)
        first = r.first_win_episode
        losses = None
        if first is not None and streak is not None:
            between = r.successes[first - 1 : streak - window]
            losses = int(sum(not won for won in between))
        parts.append(
            {
                "seed": r.seed,
                "complete_episode": r.complete_episode if r.completed else None,
                "first_win": first,
                "streak": streak,
                "check_wait": (r.complete_episode - streak)
                if r.completed and streak is not None
                else None,
                "losses_after_first_win": losses,
            }
        )
    return parts


def _median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def report(results, wall: float | None) -> tuple[dict, str]:
    """``ceiling.json``'s content and its Markdown table."""
    goal = GRID_NO_FEEDBACK_MEDIAN / 3
    rows, data = [], {"goal_median": goal, "wall_s": wall, "conditions": {}}
    for res in results:
        summary = res.summary()
        parts = run_parts(res)
        ce = summary["complete_episode"]
        entry = {
            "complete_episode": ce,
            "completion_rate": summary["completion_rate"],
            "queries": summary["queries"],
            "median_first_win": _median(p["first_win"] for p in parts),
            "median_streak": _median(p["streak"] for p in parts),
            "median_check_wait": _median(p["check_wait"] for p in parts),
            "median_losses_after_first_win": _median(p["losses_after_first_win"] for p in parts),
            "runs": parts,
        }
        data["conditions"][res.settings.name] = entry
        low = ce["median_low"]
        rows.append(
            f"| {res.settings.name} | {ce['median']:g} [{low:g}, {ce['median_high'] or '>cap'}] "
            f"| {summary['n_completed']}/{summary['n_runs']} "
            f"| {GRID_NO_FEEDBACK_MEDIAN / ce['median']:.2f}x "
            f"| {entry['median_first_win']:g} | {entry['median_streak']:g} "
            f"| {entry['median_check_wait']:g} | {entry['median_losses_after_first_win']:g} "
            f"| {'yes' if low > goal else 'no'} |"
        )
    best = min(results, key=lambda r: r.summary()["complete_episode"]["median"])
    best_low = best.summary()["complete_episode"]["median_low"]
    data["goal_out_of_reach"] = bool(best_low > goal)
    text = "\n".join(
        [
            "# The ceiling of issue 14's goal: perfect labels on the authors' protocol",
            "",
            f"`scripts/authors_ceiling.py` (its docstring holds the pre-registered question and "
            f"decision rule). 10 seeds a condition, cap 1000, flip oracle p = 1.0. The 3x goal "
            f"is a median of at most {GRID_NO_FEEDBACK_MEDIAN} / 3 = {goal:.1f} (the grid's "
            f"no feedback). Wall time: {wall:.0f} s."
            if wall
            else "",
            "",
            "| condition | median complete episode [95 %] | completed | speed-up vs 127 "
            "| first win | 32 wins in a row by | greedy check waits | episodes lost in between "
            "| interval above the goal |",
            "|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            f"Decision (the rule of the docstring): the best condition is `{best.settings.name}`, "
            f"its interval's low end {best_low:g} is "
            + (
                f"above {goal:.1f}: **the 3x goal is out of reach for this agent and completion "
                "rule whatever the labels.**"
                if best_low > goal
                else f"not above {goal:.1f}: label quality is (part of) the gap."
            ),
            "",
        ]
    )
    return data, text


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Conditions: full access, primary_20 and primary_20 with coverage selection, "
        "flip oracle p = 1.0, seeds 0-9, cap 1000.",
    )
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--from-json", default=None, help="saved runs.json to re-report")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    args = parser.parse_args()

    import logging

    from rl.result import Result
    from rl.sweep import run_sweep

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        saved = json.loads(Path(args.from_json).read_text())
        results = [Result.from_dict(r) for r in saved["results"]]
        wall = saved.get("wall_s")
    else:
        started = time.perf_counter()
        results = run_sweep(CEILING_EXPERIMENTS(), args.workers, description="ceiling")
        wall = time.perf_counter() - started
        partial = out / "runs.json.partial"
        partial.write_text(json.dumps({"wall_s": wall, "results": [r.to_dict() for r in results]}))
        partial.replace(out / "runs.json")
    data, text = report(results, wall)
    (out / "ceiling.json").write_text(json.dumps(data, indent=1))
    (out / "report.md").write_text(text)
    logging.info("wrote %s", out / "report.md")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
