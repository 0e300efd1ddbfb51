"""The paper's evaluation functions on a tiny simulated cohort (2 subjects x 2 games), and the
whole evaluations the platform's decoding jobs run (``evaluate_*``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from eeg.evaluation import (
    compare_pipelines,
    cross_validate,
    evaluate_decoders,
    evaluate_subjectivity,
    evaluate_zero_shot,
    grand_average,
    grid_shape_of,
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


# --------------------------------------------------------------------------- the jobs' evaluations
def _fast():
    """The paper's decoder with its elastic-net strength fixed (no inner CV): 20x faster."""
    from eeg.decoding import DecoderSettings

    return DecoderSettings(alpha_grid=()).make()


def _first(sessions, n=120, games=("maze",)):
    """The first ``n`` epochs of each subject's ``games``."""
    return {
        s: {g: ep.subset(np.arange(n)) for g, ep in by_game.items() if g in games}
        for s, by_game in sessions.items()
    }


def _without_timing(result):
    rows = [
        {k: v for k, v in row.items() if k not in ("decode_ms", "latency_ms")}
        for row in result["errp_figures"]
    ]
    return {**{k: v for k, v in result.items() if k != "models"}, "errp_figures": rows}


@pytest.fixture(scope="module")
def maze_sessions(sessions):
    return _first(sessions)


@pytest.fixture(scope="module")
def decoders(maze_sessions):
    steps, models = [], []
    recordings = [{"game": "maze", "simulated": True}, {"game": "maze", "simulated": True}]
    result = evaluate_decoders(
        maze_sessions, n_splits=3, seed=2, decoder=_fast(), recordings=recordings,
        evaluation="decoder job", settings={"n_splits": 3},
        on_step=lambda *a: steps.append(a), on_model=lambda *a: models.append(a),
    )  # fmt: skip
    return result, steps, models


def test_evaluate_decoders_cross_validates_and_fits_one_final_model_per_subject_and_game(
    maze_sessions, decoders
):
    result, steps, models = decoders
    json.dumps({k: v for k, v in result.items() if k != "models"}, allow_nan=False)
    assert [s[:2] for s in steps] == [(k, 6) for k in range(1, 7)]  # 2 subjects x 3 folds
    assert models == [(1, 2, "S01 maze"), (2, 2, "S02 maze")]
    within = within_game(maze_sessions, n_splits=3, seed=2, decoder=_fast())
    assert result["within_game"] == within  # the per-epoch decisions are not kept
    assert set(result["figures"]) == {"maze"}
    assert result["figures"]["maze"]["subjects"] == ["S01", "S02"]
    for fitted, subject in zip(result["models"], ("S01", "S02"), strict=True):
        ep = maze_sessions[subject]["maze"]
        assert (fitted["subject"], fitted["game"], fitted["n_epochs"]) == (subject, "maze", 120)
        assert fitted["ch_names"] == ep.ch_names and fitted["sfreq"] == ep.sfreq
        again = _fast().fit(ep.X, ep.y)  # fitted on every epoch
        np.testing.assert_allclose(
            fitted["model"].decision_function(ep.X), again.decision_function(ep.X)
        )


def test_evaluate_decoders_rows_are_the_subjects_cv_rates_and_the_label_latency(
    maze_sessions, decoders
):
    result, _, _ = decoders
    (row,) = result["errp_figures"]
    cells = [result["within_game"]["per_subject"][s]["maze"] for s in ("S01", "S02")]
    assert row["tpr_correct"] == pytest.approx(np.mean([c["specificity"] for c in cells]))
    assert row["tpr_incorrect"] == pytest.approx(np.mean([c["sensitivity"] for c in cells]))
    assert row["n_subjects"] == 2 and row["source"] == "simulated cohort"
    assert row["epoch_end_ms"] == pytest.approx(1000 * maze_sessions["S01"]["maze"].times[-1])
    assert row["decode_ms"] > 0
    assert row["latency_ms"] == pytest.approx(row["epoch_end_ms"] + row["decode_ms"])
    assert row["pace_s"] == result["figures"]["maze"]["pace_s"]
    assert row["label"].endswith("decoder job, 3-fold CV, 2 subjects (simulated cohort)")
    assert row["settings"] == {"n_splits": 3}


def test_evaluate_decoders_is_the_same_for_the_same_seed(maze_sessions, decoders):
    result, _, _ = decoders
    again = evaluate_decoders(maze_sessions, n_splits=3, seed=2, decoder=_fast(),
                              evaluation="decoder job", settings={"n_splits": 3},
                              recordings=[{"game": "maze", "simulated": True}])  # fmt: skip
    assert _without_timing(again) == _without_timing(result)  # timings are measured
    X = maze_sessions["S02"]["maze"].X
    for a, b in zip(again["models"], result["models"], strict=True):
        np.testing.assert_array_equal(
            a["model"].decision_function(X), b["model"].decision_function(X)
        )
    other = within_game(maze_sessions, n_splits=3, seed=3, decoder=_fast())
    assert other["per_subject"] != result["within_game"]["per_subject"]  # the seed is used


def test_evaluate_zero_shot_is_the_cv_the_matrix_and_the_grand_averages(sessions):
    both = _first(sessions, games=("maze", "catch"))
    calls = []
    result = evaluate_zero_shot(
        both, n_splits=3, decoder=_fast(),
        on_step=lambda *a: calls.append(("fold", *a[:2])),
        on_model=lambda *a: calls.append(("model", *a[:2])),
        on_averages=lambda: calls.append(("averages",)),
    )  # fmt: skip
    json.dumps(result, allow_nan=False)
    assert calls == [
        *(("fold", k, 12) for k in range(1, 13)),
        *(("model", k, 4) for k in range(1, 5)),
        ("averages",),
    ]
    within = result["within_game"]
    assert "decision" not in within["per_subject"]["S01"]["maze"]
    matrix = result["zero_shot"]["matrix"]
    assert matrix["maze"]["maze"]["mean"] == pytest.approx(within["summary"]["maze"]["auc"]["mean"])
    assert result["grand_average"] == grand_average(both)
    assert set(result["figures"]) == {"maze", "catch"}


def test_grid_shape_of():
    from games.maze import LAYOUT

    assert grid_shape_of("maze") == (len(LAYOUT), len(LAYOUT[0]))
    assert grid_shape_of("catch") is None


def test_evaluate_subjectivity_counts_the_decoded_labels_per_subject_and_state(maze_sessions):
    per_subject = {s: g["maze"] for s, g in maze_sessions.items()}
    folds = []
    result = evaluate_subjectivity(
        per_subject, game="maze", n_splits=3, decoder=_fast(),
        recordings=[{"simulated": False}], evaluation="subjectivity job",
        on_step=lambda done, total, label: folds.append((done, total)),
    )  # fmt: skip
    json.dumps(result, allow_nan=False)
    assert folds == [(k, 6) for k in range(1, 7)]  # one CV of 3 folds per subject, not two
    assert result["grid_shape"] == list(grid_shape_of("maze")) and result["n_splits"] == 3
    assert result["analyses"]["n_trials"] == 240
    decoded = result["per_subject_decoded"]
    trials = result["trials"]
    assert sum(t["actions"] for t in trials) == 240
    assert sum(t["wrong"] for t in trials) == sum(int(ep.y.sum()) for ep in per_subject.values())
    assert sum(t["commission"] + t["omission"] for t in trials) == sum(t["wrong"] for t in trials)
    # the errors decoded per state are the subjects' decoded labels: hits plus false alarms
    flagged = sum(
        d["n_wrong"] * d["tpr_incorrect"] + d["n_correct"] * (1 - d["tpr_correct"])
        for d in decoded.values()
    )
    assert sum(t["decoded_error"] for t in trials) == pytest.approx(flagged)
    for subject, ep in per_subject.items():
        cv = cross_validate(ep.X, ep.y, n_splits=3, decoder=_fast())
        assert decoded[subject]["auc"] == cv["auc"]  # the same folds as the analyses'
    (row,) = result["errp_figures"]
    assert row["tpr_correct"] == pytest.approx(
        np.mean([d["tpr_correct"] for d in decoded.values()])
    )
    assert row["label"] == "maze, subjectivity job, 3-fold CV, 2 subjects (lab sessions)"
    assert row["latency_ms"] == pytest.approx(row["epoch_end_ms"] + row["decode_ms"])


def test_evaluate_subjectivity_pairs_each_subjects_own_out_of_fold_labels_with_its_moves(
    maze_sessions,
):
    """Epochs of unknown outcome are left out on both sides, and subjects given in another
    order than sorted still get their own predictions: the per-subject rates and the
    per-state tally equal those built here from each subject's own CV."""
    import dataclasses

    from eeg.labelling import tally_states

    per_subject = {}
    for subject in sorted(maze_sessions, reverse=True):  # not the order results are sorted in
        ep = maze_sessions[subject]["maze"]
        y = ep.y.copy()
        y[::7] = -1  # every 7th move of unknown outcome
        per_subject[subject] = dataclasses.replace(ep, y=y)
    models = []
    result = evaluate_subjectivity(
        per_subject, game="maze", n_splits=3, decoder=_fast(),
        on_model=lambda done, total, label: models.append((done, total, label)),
    )  # fmt: skip
    assert models == [(1, 2, "S01"), (2, 2, "S02")]
    expected_states: dict = {}
    for subject, ep in sorted(per_subject.items()):
        known = ep.y >= 0
        X, y = ep.X[known], ep.y[known]
        cv = cross_validate(X, y, n_splits=3, decoder=_fast())
        predicted = np.asarray(cv["predicted"])
        assert result["per_subject_decoded"][subject] == {
            "tpr_correct": float((predicted[y == 0] == 0).mean()),
            "tpr_incorrect": float((predicted[y == 1] == 1).mean()),
            "n_correct": int((y == 0).sum()),
            "n_wrong": int((y == 1).sum()),
            "auc": cv["auc"],
        }
        tally_states([s for s, k in zip(ep.saps, known, strict=True) if k], y, predicted,
                     expected_states)  # fmt: skip
    assert result["trials"] == [
        {"state": list(state), **counts} for state, counts in sorted(expected_states.items())
    ]
    assert result["analyses"]["n_trials"] == sum(
        int((e.y >= 0).sum()) for e in per_subject.values()
    )
