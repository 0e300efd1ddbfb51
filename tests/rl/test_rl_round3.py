"""Round 3's pre-registered plan: new seeds, paired arms, stage B first, resumable units."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import authors_round3 as r3  # noqa: E402
import pytest  # noqa: E402


def test_seeds_are_new_and_every_arm_has_the_same_fifty():
    assert len(r3.SEEDS) == 50 and min(r3.SEEDS) > 19  # earlier rounds used seeds 0-19
    by_condition: dict[str, list[int]] = {}
    for _, name, s in r3.units():
        by_condition.setdefault(name, []).extend(s.seeds)
    assert all(sorted(v) == list(r3.SEEDS) for v in by_condition.values())
    assert len(by_condition["B:no_feedback"]) >= 50


def test_stage_b_runs_first_on_the_authors_exact_agent_and_units_are_unique():
    units = r3.units()
    stages = [name.split(":")[0] for _, name, _ in units]
    assert stages == sorted(stages, key=r3.STAGE_ORDER.index)
    assert stages[0] == "B"
    assert len({u for u, _, _ in units}) == len(units)
    for _, name, s in units:
        assert s.protocol == "authors" and s.max_episodes == 1000
        assert s.authors.exploration_covariance == "first_action"
        if "posterior_mean" in name:
            assert s.authors.completion_policy == "posterior_mean"
        else:
            assert s.authors.completion_policy == "network"
    alphas = {s.shaping.alpha for _, n, s in units if n.startswith("A:robust")}
    assert alphas == set(r3.ALPHAS)
    errors = {s.feedback.flip_errors for _, n, s in units if n.startswith("C:")}
    assert errors == {"per_pair", "independent"}


def test_report_of_nothing_saved_gives_no_verdict(tmp_path):
    r3.report(tmp_path)
    text = (tmp_path / "report.md").read_text()
    assert "Stage B has not finished" in text
    assert "authors_round3.py --out" in text


def test_a_saved_unit_is_not_run_again_and_the_report_reads_it(tmp_path, monkeypatch):
    tiny = [
        (uid, name, s.replace(max_episodes=2, seeds=s.seeds[:2]))
        for uid, name, s in r3.units()
        if uid
        in (
            "B_no_feedback-block0",
            "B_full_access-block0",
            "B_primary_20-block0",
            "C_primary_20_oracle_p0.83_errorsindependent-block0",
        )
    ]
    monkeypatch.setattr(r3, "units", lambda: tiny)
    monkeypatch.setattr(r3, "ROOT", tmp_path)
    r3.run(tmp_path, workers=1, max_sweeps=None)
    saved = sorted(p.name for p in (tmp_path / "runs").glob("*.json"))
    assert saved == [
        "B_full_access-block0.json",
        "B_no_feedback-block0.json",
        "B_primary_20-block0.json",
        "C_primary_20_oracle_p0.83_errorsindependent-block0.json",
    ]
    stamp = (tmp_path / "runs" / saved[0]).stat().st_mtime_ns
    r3.run(tmp_path, workers=1, max_sweeps=None)  # resumes: nothing left to run
    assert (tmp_path / "runs" / saved[0]).stat().st_mtime_ns == stamp
    import json

    data = json.loads((tmp_path / "results.json").read_text())
    assert data["conditions"]["B:no_feedback"]["n_runs"] == 2
    assert "speedup_vs_no_feedback" in data["conditions"]["B:full_access"]
    # decoded labels placed against the oracle, paired by seed (descriptive)
    placed = data["conditions"]["C:primary_20 oracle p=0.83 errors=independent"]
    assert placed["decoded_over_this_oracle"]["decoded"] == "B:primary_20"
    assert placed["decoded_over_this_oracle"]["paired"] is True
    assert (
        "decoded_over_this_oracle"
        not in data["conditions"]["C:primary_20 oracle p=0.83 errors=per_pair"]
    )  # nothing saved for it


# --- the pre-registered decision rules, on hand-built entries -----------------------------


def _entries(speedups: dict[str, tuple[float, float, float]], per_pair=None):
    """Every condition of the plan, finished, with the given ``(median, low, high)`` speed-ups
    (others 1 [0.9, 1.1]) and, for stage C, ``per_pair``: label -> ``(median, low, high)``."""
    out = {}
    for name, cond in r3.conditions().items():
        m, lo, hi = speedups.get(name, (1.0, 0.9, 1.1))
        out[name] = {
            "stage": cond["stage"],
            "complete": True,
            "units_expected": 5,
            "speedup_vs_no_feedback": {"median": m, "low": lo, "high": hi},
            "queries_saved_vs_full_access": {"median": 0.9, "low": 0.85, "high": 0.95},
        }
    ratios = {"robust_20": (1.0, 0.9, 1.1), "primary_20": (1.0, 0.9, 1.1), **(per_pair or {})}
    for label, (m, lo, hi) in ratios.items():
        out[f"C:{label} oracle p={r3.P_DECODED:g} errors=per_pair"]["per_pair_vs_independent"] = {
            "median": m, "low": lo, "high": hi,
        }  # fmt: skip
    return out


def _robust(alpha, j1="log_likelihood", check="network"):
    return f"A:robust_20 alpha={alpha:g} j1={j1} check={check}"


def test_algorithm_2_is_slower_stands_only_when_its_interval_is_below_one_at_every_alpha():
    slower_everywhere = {_robust(a, "likelihood_sum"): (0.4, 0.3, 0.6) for a in r3.ALPHAS}
    mixed = {
        _robust(0.1): (0.4, 0.3, 0.5),  # slower
        _robust(0.03): (1.1, 0.7, 1.4),  # interval across 1: neither
        _robust(0.01): (1.3, 1.1, 1.6),  # faster
    }
    verdicts = r3._verdicts(_entries({**slower_everywhere, **mixed}, {}))
    a = verdicts["A"]
    assert a["network j1=likelihood_sum"]["slower_stands"] is True
    assert a["network j1=log_likelihood"] == {
        "slower_stands": False,
        "slower_at_alpha": [0.1],
        "faster_at_alpha": [0.01],
    }
    words = r3.verdict_sentence("A", a)
    assert 'J1 = likelihood_sum: "Algorithm 2 is slower than no feedback" **stands**' in words
    assert "slower at alpha 0.1 only; not distinguishable from no feedback at alpha 0.03" in words
    assert "**faster** at alpha 0.01" in words
    # an interval that touches 1 is not "below 1"
    touching = {_robust(a, check="posterior_mean"): (0.5, 0.3, 1.0) for a in r3.ALPHAS}
    a = r3._verdicts(_entries(touching, {}))["A"]
    assert a["posterior_mean j1=log_likelihood"]["slower_stands"] is False


def test_the_error_structure_hypothesis_reads_the_per_pair_over_independent_ratio():
    verdicts = r3._verdicts(
        _entries({}, {"robust_20": (2.0, 1.2, 3.0), "primary_20": (0.7, 0.5, 0.9)})
    )
    assert verdicts["C"]["robust_20"]["hypothesis"] == "supported"  # per-pair errors slower
    assert verdicts["C"]["primary_20"]["hypothesis"] == "contradicted"
    words = r3.verdict_sentence("C", verdicts["C"])
    assert (
        "robust_20: the per-pair hypothesis is **supported** (per-pair / independent 2.00x" in words
    )
    undecided = r3._verdicts(_entries({}, {"robust_20": (1.2, 0.8, 1.9), "primary_20": (1, 1, 1)}))
    assert {v["hypothesis"] for v in undecided["C"].values()} == {"undecided"}


def test_a_stage_with_one_unit_missing_gives_no_verdict_while_the_others_do():
    entries = _entries({"B:primary_20": (2.3, 1.6, 2.9)}, {"robust_20": (1, 1, 1)})
    entries["C:primary_20 oracle p=0.83 errors=independent"]["complete"] = False
    verdicts = r3._verdicts(entries)
    assert verdicts["C"] == "not finished: no verdict"
    assert verdicts["B"] == {
        "primary_confirmed": True,
        "goal_met": {"B:primary_20": True, "B:primary_20_coverage": False},
    }


# --- the completion-wait diagnostic -------------------------------------------------------


def _run(checks, complete=None, successes=()):
    """A run whose greedy check ran at ``checks``: ``[(episode, failing cells, wall), ...]``
    (the rest of its failing cells two-cycle)."""
    from types import SimpleNamespace

    info = {}
    if checks:
        info["check_diagnostic"] = [
            {"episode": ep, "failing_cells": f, "wall": w, "two_cycle": f - w, "longer_loop": 0,
             "beta": 0.5, "shaping_mean": 0.1}
            for ep, f, w in checks
        ]  # fmt: skip
    return SimpleNamespace(
        info=info,
        completed=complete is not None,
        complete_episode=complete,
        successes=list(successes),
    )


def test_the_wait_diagnostic_splits_reaching_the_streak_from_the_wait_after_it():
    from types import SimpleNamespace

    wins = [True] * 100
    lossy = [True] * 50 + [False, False] + [True] * 48  # 2 of the 50 episodes after 50 lost
    diagnosed_unit = SimpleNamespace(
        runs=[
            _run([(40, 0, 0)], complete=40, successes=wins),  # the first check passed
            _run([(50, 4, 3), (51, 2, 1), (100, 0, 0)], complete=100, successes=lossy),
            _run([]),  # never reached the streak: records no check
        ]
    )
    unit_before_the_diagnostic = SimpleNamespace(runs=[_run([]), _run([])])
    w = r3._wait_diagnostic([diagnosed_unit, unit_before_the_diagnostic])
    assert w["n_runs"] == 2 and w["n_runs_diagnosed"] == 3
    assert w["streak_episode_median"] == 45.0
    assert w["wait_median"] == 25.0  # waits of 0 and 50 episodes
    assert w["wait_lost_share_mean"] == pytest.approx(2 / 50)  # the run with no wait has no share
    assert w["failed_checks_per_run_median"] == 1.0
    assert w["failing_cells_mean"] == 3.0
    assert w["share_wall"] == 4 / 6
    assert w["beta_first_failed_median"] == 0.5 and w["beta_at_pass_median"] == 0.5
    assert r3._wait_diagnostic([unit_before_the_diagnostic]) is None
