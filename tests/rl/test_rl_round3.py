"""Round 3's pre-registered plan: new seeds, paired arms, stage B first, resumable units."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import authors_round3 as r3  # noqa: E402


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
        if uid in ("B_no_feedback-block0", "B_full_access-block0")
    ]
    monkeypatch.setattr(r3, "units", lambda: tiny)
    monkeypatch.setattr(r3, "ROOT", tmp_path)
    r3.run(tmp_path, workers=1, max_sweeps=None)
    saved = sorted(p.name for p in (tmp_path / "runs").glob("*.json"))
    assert saved == ["B_full_access-block0.json", "B_no_feedback-block0.json"]
    stamp = (tmp_path / "runs" / saved[0]).stat().st_mtime_ns
    r3.run(tmp_path, workers=1, max_sweeps=None)  # resumes: nothing left to run
    assert (tmp_path / "runs" / saved[0]).stat().st_mtime_ns == stamp
    import json

    data = json.loads((tmp_path / "results.json").read_text())
    assert data["conditions"]["B:no_feedback"]["n_runs"] == 2
    assert "speedup_vs_no_feedback" in data["conditions"]["B:full_access"]
