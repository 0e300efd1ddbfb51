"""How fast can the authors' agent complete with perfect labels? The ceiling of issue 14's goal.

    .venv/bin/python scripts/authors_ceiling.py --out rl/results/authors-ceiling   # both parts
    .venv/bin/python scripts/authors_ceiling.py --out DIR --part accuracy          # one part
    .venv/bin/python scripts/authors_ceiling.py --out DIR --report-only            # re-report

Each part is saved as ``DIR/runs-<part>.json`` and not run again; the report (``report.md``,
``ceiling.json``) covers the parts saved.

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

:func:`ceiling_experiments` (the grid's seeds 0-9, cap 1000, the default settings of every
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

**Second part, the accuracy curve** (``--part accuracy``; fixed on 17 Dec 2026 after the first
part had run, before this part ran): the first part found that perfect labels let the primary
variant with coverage selection meet goal 2's speed (>= 2.25x with >= 80 % fewer queries than
full access), where the grid's decoded labels (accuracy ~0.83) do not. Which label accuracy
does goal 2 need? :func:`accuracy_curve_experiments`: primary_20 and primary_20_coverage from
the flip oracle at p = 0.8, 0.85, 0.9, 0.95 (:data:`ACCURACY_CURVE`), the same seeds and cap.
Decision rule: the lowest p at which primary_20_coverage's median is at most 127 / 2.25 = 56.4
is the accuracy goal 2 needs (none: even 0.95 is not enough).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

GRID_NO_FEEDBACK_MEDIAN = 127
"""The grid's no-feedback median when these rules were fixed (the first run of its primary
stage), the goals' reference the rules name; the stage's rerun on shared labels gave 133."""


def ceiling_experiments():
    """The three conditions above, 10 seeds each."""
    import dataclasses

    from rl.reproduce import AUTHORS_CAP, ROUNDS_1_2_AGENT
    from rl.settings import PRIMARY_METHOD, FeedbackSettings, Settings, ShapingSettings

    perfect = FeedbackSettings(kind="flip_oracle", accuracy=1.0)
    base = Settings(
        protocol="authors",
        seeds=tuple(range(10)),
        max_episodes=AUTHORS_CAP,
        shaping=ShapingSettings(),
        feedback=perfect,
        authors=ROUNDS_1_2_AGENT,  # what it ran with (the per-action correction)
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


ACCURACY_CURVE = (0.8, 0.85, 0.9, 0.95)
"""Flip-oracle accuracies of the second part."""


def accuracy_curve_experiments():
    """primary_20 and primary_20_coverage at each accuracy of :data:`ACCURACY_CURVE`."""
    import dataclasses

    from rl.settings import FeedbackSettings

    primary, coverage = ceiling_experiments()[1:]
    out = []
    for p in ACCURACY_CURVE:
        fb = FeedbackSettings(kind="flip_oracle", accuracy=p)
        for base, label in ((primary, "primary_20"), (coverage, "primary_20_coverage")):
            out.append(dataclasses.replace(base, feedback=fb, name=f"{label}, p = {p:g}"))
    return out


PARTS = {"ceiling": ceiling_experiments, "accuracy": accuracy_curve_experiments}
"""Part -> its pre-registered list (functions, so that ``--help`` needs no torch)."""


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


GRID_NO_FEEDBACK_RUNS = ROOT / "rl/results/authors-grid/runs-primary.json"
"""The grid's saved no-feedback runs (seeds 0-9, the same agent), against which each
condition's speed-up also gets a bootstrap interval paired by seed."""


def grid_no_feedback():
    """The grid's no-feedback runs (:data:`GRID_NO_FEEDBACK_RUNS`), or None if not saved."""
    from rl.result import Result

    if not GRID_NO_FEEDBACK_RUNS.exists():
        return None
    saved = json.loads(GRID_NO_FEEDBACK_RUNS.read_text())
    for r in saved["results"]:
        if r["settings"]["method"] == "no_feedback":
            return Result.from_dict(r)
    return None


def _row(name: str, summary: dict, entry: dict, goal: float) -> str:
    from rl.survival import format_ratio

    ce = summary["complete_episode"]
    high = ce["median_high"]
    return (
        f"| {name} | {ce['median']:g} [{ce['median_low']:g}, "
        f"{'> cap' if high is None else f'{high:g}'}] "
        f"| {summary['n_completed']}/{summary['n_runs']} "
        f"| {GRID_NO_FEEDBACK_MEDIAN / ce['median']:.2f}x "
        f"| {format_ratio(entry.get('speedup_vs_no_feedback'))} "
        f"| {summary['queries']['mean']:.0f} "
        f"| {entry['median_first_win']:g} | {entry['median_streak']:g} "
        f"| {entry['median_check_wait']:g} | {entry['median_losses_after_first_win']:g} "
        f"| {'yes' if ce['median_low'] > goal else 'no'} |"
    )


def report(parts: dict[str, tuple[list, float | None]]) -> tuple[dict, str]:
    """``ceiling.json``'s content and ``report.md``'s text, for the parts saved so far
    (part -> its results and wall time)."""
    goal3 = GRID_NO_FEEDBACK_MEDIAN / 3
    goal2 = GRID_NO_FEEDBACK_MEDIAN / 2.25
    data: dict = {"goal_3x_median": goal3, "goal_2_25x_median": goal2, "parts": {}}
    header = [
        "| condition | median complete episode [95 %] | completed | speed-up vs 127 "
        "| speed-up vs the grid's no feedback [95 %, paired by seed] | queries "
        "| first win | 32 wins in a row by | greedy check waits | episodes lost in between "
        "| interval above 42.3 |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    from rl.report import ratio_intervals

    nf = grid_no_feedback()
    lines = [
        "# The ceiling of issue 14's goals: better labels on the authors' protocol",
        "",
        "`scripts/authors_ceiling.py` (its docstring holds the pre-registered questions and "
        "decision rules). 10 seeds a condition (0-9, the grid's), cap 1000, flip-oracle labels. "
        f"Speed-ups against the grid's no-feedback median {GRID_NO_FEEDBACK_MEDIAN}: 3x is a "
        f"median of at most {goal3:.1f}, 2.25x of at most {goal2:.1f}. Medians over runs "
        "for the split columns. Kaplan-Meier medians exact at S = 1/2 (`rl.survival`, since "
        "23 Dec 2026: before, a product of exactly 1/2 could compute above it and move the "
        "median to the next completion, as it did for primary_20 with perfect labels, 57 "
        "printed, 45 exact). The speed-up against the grid's saved no-feedback runs (seeds 0-9, "
        "the same agent) carries a bootstrap 95 % interval paired by seed.",
        "",
    ]
    for part, (results, wall) in parts.items():
        conditions = {}
        rows = []
        for res in results:
            summary = res.summary()
            runs = run_parts(res)
            entry = {
                "accuracy": res.settings.feedback.accuracy,
                "complete_episode": summary["complete_episode"],
                "completion_rate": summary["completion_rate"],
                "queries": summary["queries"],
                "median_first_win": _median(r["first_win"] for r in runs),
                "median_streak": _median(r["streak"] for r in runs),
                "median_check_wait": _median(r["check_wait"] for r in runs),
                "median_losses_after_first_win": _median(r["losses_after_first_win"] for r in runs),
                "runs": runs,
            }
            if nf is not None:
                entry.update(
                    ratio_intervals(
                        res.runs, res.settings.max_episodes, nf.runs, None, nf.settings.max_episodes
                    )
                )
            conditions[res.settings.name] = entry
            rows.append(_row(res.settings.name, summary, entry, goal3))
        medians = {name: e["complete_episode"]["median"] for name, e in conditions.items()}
        if part == "ceiling":
            best = min(medians, key=medians.get)
            low = conditions[best]["complete_episode"]["median_low"]
            decision = {"best": best, "goal_3x_out_of_reach": bool(low > goal3)}
            verdict = f"the best condition is `{best}`, its interval's low end {low:g} is " + (
                f"above {goal3:.1f}: **the 3x goal is out of reach for this agent and "
                "completion rule whatever the labels.**"
                if low > goal3
                else f"not above {goal3:.1f}: label quality is (part of) the gap."
            )
            title = "## Perfect labels (p = 1.0)"
        else:
            enough = sorted(
                e["accuracy"]
                for name, e in conditions.items()
                if "coverage" in name and e["complete_episode"]["median"] <= goal2
            )
            needed = enough[0] if enough else None
            decision = {"accuracy_goal_2_needs": needed}
            verdict = (
                f"primary_20_coverage's median is at most {goal2:.1f} (2.25x) from p = "
                f"{needed:g} on: **goal 2 needs labels of accuracy about {needed:g}.**"
                if needed is not None
                else f"primary_20_coverage's median is above {goal2:.1f} at every accuracy "
                "up to 0.95: **goal 2 needs better than 0.95.**"
            )
            title = "## The accuracy curve (p = 0.8 to 0.95)"
        data["parts"][part] = {"wall_s": wall, "conditions": conditions, **decision}
        wall_text = f" Wall time {wall:.0f} s on the 2 cores." if wall else ""
        lines += [title, "", *header, *rows, "", f"Decision: {verdict}{wall_text}", ""]
    return data, "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Parts: ceiling (full access, primary_20 and primary_20_coverage at p = 1.0); "
        "accuracy (primary_20 and primary_20_coverage at p = "
        + ", ".join(f"{p:g}" for p in ACCURACY_CURVE)
        + "). Seeds 0-9, cap 1000.",
    )
    parser.add_argument("--out", required=True, help="output folder (parts saved in it)")
    parser.add_argument(
        "--part", nargs="+", choices=list(PARTS), default=list(PARTS), help="parts to run"
    )
    parser.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    parser.add_argument("--report-only", action="store_true", help="re-report saved parts")
    args = parser.parse_args()

    import logging

    from rl.result import Result
    from rl.sweep import run_sweep

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        for part in args.part:
            path = out / f"runs-{part}.json"
            if path.exists():
                logging.info("part %s already saved, not run again", part)
                continue
            started = time.perf_counter()
            results = run_sweep(PARTS[part](), args.workers, description=part)
            wall = time.perf_counter() - started
            partial = path.with_suffix(".json.partial")
            partial.write_text(
                json.dumps({"wall_s": wall, "results": [r.to_dict() for r in results]})
            )
            partial.replace(path)  # saved whole or not at all
    parts = {}
    for part in PARTS:
        path = out / f"runs-{part}.json"
        if path.exists():
            saved = json.loads(path.read_text())
            parts[part] = ([Result.from_dict(r) for r in saved["results"]], saved.get("wall_s"))
    if not parts:
        raise SystemExit(f"{out}: no part saved yet (runs-<part>.json)")
    data, text = report(parts)
    (out / "ceiling.json").write_text(json.dumps(data, indent=1))
    (out / "report.md").write_text(text)
    logging.info("wrote %s", out / "report.md")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
