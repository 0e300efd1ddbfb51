"""The paper's evaluation functions on a tiny simulated cohort (2 subjects x 2 games)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from eeg.evaluation import (
    compare_pipelines,
    cross_validate,
    grand_average,
    subjectivity,
    within_game,
    zero_shot,
)


@pytest.fixture(scope="module")
def within(sessions):
    return within_game(sessions, n_splits=5)


def test_cross_validate_deterministic(sessions):
    ep = sessions["S01"]["maze"]
    a = cross_validate(ep.X, ep.y, n_splits=4, seed=1)
    b = cross_validate(ep.X, ep.y, n_splits=4, seed=1)
    assert a == b and len(a["fold_auc"]) == 4 and len(a["decision"]) == len(ep)


def test_within_game(within):
    json.dumps(within, allow_nan=False)
    assert set(within["per_subject"]) == {"S01", "S02"}
    for game in ("maze", "catch"):
        auc = within["summary"][game]["auc"]
        assert auc["n"] == 2 and 0.7 < auc["mean"] < 0.999


def test_zero_shot_above_chance(sessions, within):
    zs = zero_shot(sessions, within=within)
    json.dumps(zs, allow_nan=False)
    assert zs["games"] == ["maze", "catch"]
    m = zs["matrix"]
    assert m["maze"]["maze"]["mean"] == pytest.approx(within["summary"]["maze"]["auc"]["mean"])
    assert m["catch"]["maze"]["mean"] > 0.65 and m["maze"]["catch"]["mean"] > 0.65
    assert set(zs["catch_to_maze"]) == {"S01", "S02"}


def test_grand_average(sessions):
    ga = grand_average(sessions)
    json.dumps(ga, allow_nan=False)
    assert ga["channels"] == ["Fz", "Cz"]  # FCz is not in the montage
    assert len(ga["times"]) == 101
    for game in ("maze", "catch"):
        assert ga["per_game"][game]["negative_peak"]["Fz"]["amplitude_uv"] < 0


def test_subjectivity_structure(sessions):
    res = subjectivity({s: g["maze"] for s, g in sessions.items()}, n_splits=5)
    json.dumps(res, allow_nan=False)
    e1 = res["experiment1"]
    for s in ("S01", "S02"):
        for kind in ("errp", "non_errp"):
            assert 0 <= e1["per_subject"][s][kind]["mean"] <= 1
    assert res["experiment2"]["levene"]["p_value"] >= 0
    maps = res["experiment3"]["errp"]["mean"]
    assert len(maps) == 10 and len(maps[0]) == 10
    assert maps[0][0] is None  # a wall cell: no SAP
    e4 = res["experiment4"]
    assert e4["n_saps"]["commission"] > 0 and e4["n_saps"]["omission"] > 0
    assert 0 <= e4["top5_commission"] <= 5


def test_compare_pipelines(sessions):
    ep = sessions["S02"]["maze"]
    res = compare_pipelines(ep.X, ep.y, n_splits=3)
    assert set(res) == {"errp_lab", "authors", "moabb_xdawn_ts_lr"}
    for r in res.values():
        assert 0.6 < r["auc"] <= 1 and r["fit_time_s"] > 0
    assert np.isfinite([r["auc_std"] for r in res.values()]).all()


def test_long_evaluations_report_every_fold_and_stop_where_the_caller_raises(sessions):
    steps: list[tuple[int, int, str]] = []

    def record(done: int, total: int, label: str) -> None:
        steps.append((done, total, label))

    within = within_game(sessions, n_splits=3, on_step=record)
    items = sum(len(games) for games in sessions.values())  # subject-games
    assert [s[0] for s in steps] == list(range(1, 3 * items + 1))
    assert {s[1] for s in steps} == {3 * items} and steps[0][2].endswith("fold 1/3")
    steps.clear()
    zero_shot(sessions, within=within, on_step=record)
    assert [s[:2] for s in steps] == [(k, items) for k in range(1, items + 1)]
    assert "trained on" in steps[0][2]
    steps.clear()
    subjectivity({s: g["maze"] for s, g in sessions.items()}, n_splits=3, on_step=record)
    assert [s[0] for s in steps] == list(range(1, 3 * len(sessions) + 1))

    class Stop(Exception):
        pass

    def stop_at_second(done: int, total: int, label: str) -> None:
        if done == 2:
            raise Stop

    with pytest.raises(Stop):  # a cancelled job stops at its next fold
        within_game(sessions, n_splits=3, on_step=stop_at_second)
