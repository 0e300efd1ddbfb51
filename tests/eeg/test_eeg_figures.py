"""The data of a decoder's figures (eeg.figures): ROC, confusion, waveform, intervals, pace."""

from __future__ import annotations

import json

import numpy as np
import pytest

from eeg.figures import (
    chance_auc,
    combine_waves,
    confusion_at,
    decoder_figures,
    difference_wave,
    mean_interval,
    mean_roc,
    median_pace_s,
    roc_points,
)
from eeg.preprocessing import EpochSet


def test_mean_interval_is_the_t_interval_and_none_for_one_value():
    out = mean_interval([0.7, 0.8, 0.9])
    assert out["mean"] == pytest.approx(0.8) and out["n"] == 3
    # t(0.975, 2) = 4.3027; SD 0.1; half-width 4.3027 * 0.1 / sqrt(3)
    assert out["high"] - out["mean"] == pytest.approx(4.3027 * 0.1 / np.sqrt(3), rel=1e-4)
    assert out["low"] == pytest.approx(2 * 0.8 - out["high"])
    one = mean_interval([0.7, None, float("nan")])
    assert one["mean"] == 0.7 and one["n"] == 1 and one["low"] is None and one["high"] is None


def test_chance_auc_upper_bound_shrinks_with_more_epochs():
    small, large = chance_auc(10, 30), chance_auc(100, 300)
    assert small["chance"] == 0.5 and 0.5 < large["upper"] < small["upper"] < 1
    # n1 = 10, n2 = 30: SD = sqrt(41 / 3600) = 0.1067; one-sided 95 %: 0.5 + 1.645 SD
    assert small["upper"] == pytest.approx(0.5 + 1.6449 * np.sqrt(41 / 3600), rel=1e-3)
    assert chance_auc(0, 5)["upper"] is None


def test_roc_points_and_their_vertical_average():
    labels = [0, 0, 1, 1]
    perfect = roc_points(labels, [-2.0, -1.0, 1.0, 2.0])
    assert perfect["auc"] == 1.0 and perfect["fpr"][0] == 0 and perfect["tpr"][-1] == 1
    swapped = roc_points(labels, [1.0, -2.0, -1.0, 2.0])  # one error ranked below a correct
    assert swapped["auc"] == 0.75
    average = mean_roc([perfect, swapped], points=5)
    assert average["n"] == 2 and average["fpr"] == [0.0, 0.25, 0.5, 0.75, 1.0]
    # at FPR 0: perfect reaches TPR 1, swapped 0.5 (the error above every correct one)
    assert average["tpr"][0] == pytest.approx(0.75) and average["tpr"][-1] == 1.0
    assert average["tpr_sd"][0] == pytest.approx(np.std([1.0, 0.5], ddof=1), abs=1e-4)
    with pytest.raises(ValueError, match="both"):
        roc_points([1, 1], [0.1, 0.2])


def test_confusion_at_the_operating_point_counts_each_cell():
    labels = [1, 1, 1, 0, 0, 0, 0]
    decision = [0.5, 2.0, -0.1, -1.0, 0.3, -0.2, 0.0]  # 0.0 is not above the threshold
    c = confusion_at(labels, decision)
    assert (c["tp"], c["fn"], c["tn"], c["fp"]) == (2, 1, 3, 1)
    assert c["sensitivity"] == pytest.approx(2 / 3) and c["specificity"] == pytest.approx(3 / 4)
    strict = confusion_at(labels, decision, threshold=1.0)
    assert (strict["tp"], strict["fp"]) == (1, 0)


def _epochs(seed: int, n_err: int = 20, n_cor: int = 40, effect_uv: float = 5.0) -> EpochSet:
    rng = np.random.default_rng(seed)
    times = np.linspace(-0.2, 0.8, 51)
    y = np.array([1] * n_err + [0] * n_cor)
    X = rng.normal(0, 2e-6, (len(y), 3, len(times)))
    bump = effect_uv * 1e-6 * np.exp(-(((times - 0.3) / 0.05) ** 2))
    X[y == 1, :2] += bump  # on Fz and Cz, not on the occipital channel
    return EpochSet(X, y, [], times, ["Fz", "Cz", "O1"], 64.0)


def test_difference_wave_is_error_minus_correct_at_the_fronto_central_mean():
    ep = _epochs(0)
    wave = difference_wave(ep)
    assert wave["channels"] == ["Fz", "Cz"] and (wave["n_error"], wave["n_correct"]) == (20, 40)
    fc = ep.X[:, :2].mean(axis=1) * 1e6
    expected = fc[ep.y == 1].mean(0) - fc[ep.y == 0].mean(0)
    assert np.allclose(wave["difference_uv"], expected)
    peak = int(np.argmax(wave["difference_uv"]))
    assert abs(wave["times"][peak] - 0.3) < 0.05 and wave["difference_uv"][peak] > 3
    assert all(s > 0 for s in wave["se_uv"])
    assert difference_wave(ep, channels=("Pz",)) is None
    assert difference_wave(ep.subset(ep.y == 0)) is None


def test_combine_waves_band_across_subjects_or_by_epochs():
    one = combine_waves([difference_wave(_epochs(1))])
    assert one["n_subjects"] == 1 and "by epochs" in one["band"]
    se = difference_wave(_epochs(1))["se_uv"]
    assert one["band_uv"][10] == pytest.approx(1.95996 * se[10], rel=1e-3)
    waves = [difference_wave(_epochs(s)) for s in (1, 2, 3)]
    three = combine_waves(waves, min_subjects=3)
    assert three["n_subjects"] == 3 and three["n_error"] == 60
    assert "across 3 subjects" in three["band"]
    stack = np.array([w["difference_uv"] for w in waves])
    assert three["mean_uv"][25] == pytest.approx(stack[:, 25].mean(), abs=1e-3)
    half = 4.3027 * stack[:, 25].std(ddof=1) / np.sqrt(3)
    assert three["band_uv"][25] == pytest.approx(half, rel=1e-3)
    # fewer than MIN_SUBJECTS_ACROSS (5): by epochs, the SE of the mean of the differences
    few = combine_waves(waves)
    assert "by epochs (3 subjects)" in few["band"] and few["mean_uv"] == three["mean_uv"]
    se = np.sqrt(sum(np.asarray(w["se_uv"][25]) ** 2 for w in waves)) / 3
    assert few["band_uv"][25] == pytest.approx(1.95996 * se, rel=1e-3)
    assert combine_waves([None]) is None


def test_auc_interval_across_subjects_or_their_folds_clipped_to_0_1():
    from eeg.figures import auc_interval

    five = [{"auc": a, "fold_auc": [a, a]} for a in (0.6, 0.7, 0.8, 0.9, 0.95)]
    across = auc_interval(five)
    assert across["across"] == "subjects" and across["n"] == 5
    assert across["mean"] == pytest.approx(0.79)
    two = [{"auc": 0.9, "fold_auc": [0.8, 1.0, 0.9]}, {"auc": 0.7, "fold_auc": [0.6, 0.8, 0.7]}]
    folds = auc_interval(two)
    assert folds["across"] == "folds of 2 subjects" and folds["n"] == 6
    assert folds["mean"] == pytest.approx(0.8)
    sd = np.std([0.8, 1.0, 0.9, 0.6, 0.8, 0.7], ddof=1)
    assert folds["high"] - 0.8 == pytest.approx(2.5706 * sd / np.sqrt(6), rel=1e-3)
    wide = auc_interval([{"auc": 0.95, "fold_auc": [0.9, 1.0]}])
    assert wide["high"] == 1.0  # t(0.975, 1) * 0.07 would pass 1: clipped


def test_median_pace_ignores_pauses_between_episodes():
    onsets = [10.0, 11.5, 13.0, 14.5, 30.0, 31.5, 33.0, float("nan")]
    assert median_pace_s(onsets) == 1.5
    assert median_pace_s([3.0]) is None


@pytest.fixture(scope="module")
def within_with_decisions(sessions):
    from eeg.evaluation import within_game

    return within_game(sessions, n_splits=3, keep_decisions=True)


def test_decoder_figures_per_game_from_the_out_of_fold_decisions(sessions, within_with_decisions):
    figures = decoder_figures(sessions, within_with_decisions)
    json.dumps(figures, allow_nan=False)
    assert list(figures) == ["catch", "maze"] or set(figures) == {"catch", "maze"}
    maze = figures["maze"]
    cells = [within_with_decisions["per_subject"][s]["maze"] for s in ("S01", "S02")]
    assert maze["auc"]["across"] == "folds of 2 subjects" and maze["auc"]["n"] == 2 * 3
    assert maze["auc"]["mean"] == pytest.approx(np.mean([c["auc"] for c in cells]))
    assert maze["auc"]["low"] < maze["auc"]["mean"] < maze["auc"]["high"]
    confusion = maze["confusion"]
    assert confusion["tp"] + confusion["fn"] == sum(c["n_errors"] for c in cells)
    assert confusion["tp"] + confusion["fn"] + confusion["tn"] + confusion["fp"] == sum(
        c["n_epochs"] for c in cells
    )
    # The stored sensitivity is the mean over folds; the confusion's is of all epochs: close.
    assert confusion["sensitivity"] == pytest.approx(
        np.mean([c["sensitivity"] for c in cells]), abs=0.08
    )
    roc = maze["roc"]
    assert roc["n"] == 2 and roc["tpr"][-1] == 1.0
    assert np.mean(roc["tpr"]) > 0.7  # the area under the averaged curve: above chance
    assert maze["chance"]["chance"] == 0.5 and 0.5 < maze["chance"]["upper"] < maze["auc"]["mean"]
    wave = maze["waveform"]
    assert wave["n_subjects"] == 2 and wave["n_error"] == maze["n_errors"]
    assert set(wave["channels"]) <= {"Fz", "FCz", "Cz", "FC1", "FC2"} and wave["channels"]
    assert maze["pace_s"] == pytest.approx(1.5, abs=0.05)  # simulate_session's interval


def test_one_subject_gets_an_interval_across_its_folds(sessions, within_with_decisions):
    one = {"per_subject": {"S01": within_with_decisions["per_subject"]["S01"]}}
    figures = decoder_figures({"S01": sessions["S01"]}, one)
    auc = figures["maze"]["auc"]
    assert auc["across"] == "folds of 1 subject" and auc["n"] == 3
    assert auc["mean"] == pytest.approx(np.mean(one["per_subject"]["S01"]["maze"]["fold_auc"]))
    assert "one subject" in figures["maze"]["waveform"]["band"]


def test_decoder_figures_need_the_decisions(sessions):
    from eeg.evaluation import within_game

    plain = within_game({"S01": {"maze": sessions["S01"]["maze"]}}, n_splits=2)
    with pytest.raises(ValueError, match="keep_decisions"):
        decoder_figures(sessions, plain)
