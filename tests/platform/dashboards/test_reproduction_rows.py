"""The RL dashboard's reproduction table is read from a reproduction's results.json."""

import json
from pathlib import Path

from dashboards.selectors import reproduction_rows

RESULTS = Path(__file__).resolve().parents[3] / "rl" / "results" / "authors-quick" / "results.json"


def test_rows_carry_medians_intervals_and_completion_from_the_stored_results():
    result = json.loads(RESULTS.read_text())
    rows = {(r["method"], r["observer"]): r for r in reproduction_rows(result)}
    primary = rows[("primary_20", "simulated subjects")]
    entry = result["rl"]["maze"]["primary_20"]
    assert primary["complete_episode_median"] == entry["complete_episode"]["median"]
    assert primary["complete_episode_median_low"] == entry["complete_episode"]["median_low"]
    assert primary["completion_rate"] == entry["completion_rate"] == 1.0
    robust = rows[("robust_20", "simulated subjects")]
    stored = result["rl"]["maze"]["robust_20"]
    assert robust["complete_episode_median"] == stored["complete_episode"]["median"]
    assert robust["completion_rate"] == stored["completion_rate"] < 1.0
    assert robust["complete_episode_median_high"] is None  # past the cap: shown as "> cap"
    assert robust["cap"] == 300
    calibration = rows[("full_access", "flip oracle p = 0.8")]
    assert calibration["runs"] == 3
    order = [r["method"] for r in reproduction_rows(result)]
    assert order.index("no_feedback") < order.index("full_access") < order.index("robust_20")


def test_rows_show_the_stored_ratio_intervals():
    grid = RESULTS.parents[1] / "authors-grid" / "results.json"
    result = json.loads(grid.read_text())
    rows = {(r["method"], r["observer"]): r for r in reproduction_rows(result)}
    stored = result["rl"]["maze"]["primary_20"]["speedup_vs_no_feedback"]
    row = rows[("primary_20", "simulated subjects")]
    assert (row["speedup_low"], row["speedup_high"]) == (stored["low"], stored["high"])
    assert (
        row["speedup_text"]
        == f"{stored['median']:.2f}x [{stored['low']:.2f}, {stored['high']:.2f}]"
    )
    assert row["queries_saved_text"].endswith("]")
    assert rows[("no_feedback", "simulated subjects")]["speedup_text"] is None
