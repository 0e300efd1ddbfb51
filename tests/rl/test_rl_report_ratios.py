"""Every ratio in the RL outputs carries a bootstrap interval, paired by seed."""

from __future__ import annotations

import json

from errp.cli import build_parser
from rl.report import aggregate, ratio_intervals, render_markdown
from rl.result import Result, RunResult
from rl.settings import FeedbackSettings, Settings


def _run(seed, complete, queries=0, cap=100):
    n = complete if complete is not None else cap
    successes = [False] * (n - 1) + [complete is not None]
    return RunResult(
        seed=seed,
        successes=successes,
        success_rate=[0.0] * n,
        complete_episode=complete,
        queries=queries,
    )


def test_ratio_intervals_of_runs_by_seed():
    nf = [_run(s, c) for s, c in zip(range(6), (80, 90, 100, 100, 110, 120), strict=True)]
    fa = [_run(s, c, 1000) for s, c in zip(range(6), (60, 62, 70, 66, 64, 58), strict=True)]
    method = [_run(s, c, 200) for s, c in zip(range(6), (40, 45, 50, 50, 55, 60), strict=True)]
    out = ratio_intervals(method, 100, nf, fa)
    sp, q = out["speedup_vs_no_feedback"], out["queries_saved_vs_full_access"]
    assert sp["paired"] and q["paired"]
    assert sp["median"] == 100 / 50  # KM medians 100 and 50 (no censoring, ties at the half)
    assert sp["low"] <= 2.0 <= sp["high"]
    assert abs(q["median"] - 0.8) < 1e-12
    assert ratio_intervals(method, 100, nf, fa) == out  # seeded: the same every time
    assert "queries_saved_vs_full_access" not in ratio_intervals(nf, 100, nf, fa)


def test_every_method_entry_and_the_report_carry_the_intervals():
    base = Settings(protocol="authors", max_episodes=100, seeds=tuple(range(6)))
    fb = FeedbackSettings(kind="simulated_subject", subject="S01")
    results = [
        Result(base, [_run(s, 100 + 3 * s) for s in range(6)]),
        Result(
            base.replace(method="full_access", feedback=fb),
            [_run(s, 70 + s, 900) for s in range(6)],
        ),
        Result(
            base.replace(method="advantage", feedback=fb),
            [_run(s, 50 + s, 100) for s in range(6)],
        ),
    ]
    maze = aggregate(results)["rl"]["maze"]
    for label in ("full_access", "advantage_20", "primary_20"):
        assert {"median", "low", "high"} <= set(maze[label]["speedup_vs_no_feedback"])
    assert "queries_saved_vs_full_access" in maze["primary_20"]
    assert "queries_saved_vs_full_access" not in maze["full_access"]
    data = {
        "rl": {"maze": maze},
        "headline": {"speed_up_primary_20": 2.0},
        "meta": {},
        "calibration": {},
        "decoding": {"available": False, "reason": "test"},
        "paper": {},
    }
    text = render_markdown(data, results)
    sp = maze["primary_20"]["speedup_vs_no_feedback"]
    assert f"{sp['median']:.2f}x [{sp['low']:.2f}, {sp['high']:.2f}]" in text


def test_errp_rl_json_carries_the_ratios(capsys):
    args = build_parser().parse_args(
        ["rl", "--protocol", "authors", "--method", "no_feedback,full_access", "--feedback",
         "oracle", "--accuracy", "0.8", "--seeds", "2", "--max-episodes", "2", "--json",
         "--workers", "1", "--no-progress"]
    )  # fmt: skip
    assert args.func(args) == 0
    summaries = json.loads(capsys.readouterr().out)
    by_label = {s["label"]: s for s in summaries}
    assert "speedup_vs_no_feedback" not in by_label["no_feedback"]
    sp = by_label["full_access"]["speedup_vs_no_feedback"]
    assert {"median", "low", "high"} <= set(sp) and sp["paired"]
