"""The simulated observer: a generative EEG model that must look like EEG and be seeded."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from eeg.io.base import saps_from_raw
from eeg.preprocessing import PreprocessingSettings, epochs_from_raw, filter_data
from eeg.simulate import (
    COHORT12_IDS,
    SimulatedSubject,
    cohort,
    cohort12,
    simulate_recording,
    simulate_session,
    snr_levels,
)
from eeg.simulate_params import SubjectParams, draw_subject_params
from games.sap import SAP


def test_recording_layout(small_raw, maze_saps):
    raw = small_raw
    assert raw.info["sfreq"] == 125.0
    assert raw.ch_names[:3] == ["Pz", "F4", "C4"] and len(raw.ch_names) == 16
    assert set(raw.get_channel_types()) == {"eeg"}
    assert raw.get_montage() is not None
    assert len(raw.annotations) == len(maze_saps)
    back = saps_from_raw(raw)
    assert back == maze_saps
    assert [s.onset for s in back] == pytest.approx([s.onset for s in maze_saps])


def test_cyton_montage(subjects, maze_saps):
    raw = simulate_recording(subjects[1], maze_saps[:5], montage="cyton", seed=0)
    assert raw.info["sfreq"] == 250.0 and raw.ch_names == [
        "Fp1",
        "F3",
        "Fz",
        "F4",
        "C3",
        "Cz",
        "C4",
        "Pz",
    ]


def test_same_seed_same_recording(subjects, maze_saps):
    a = simulate_recording(subjects[0], maze_saps[:10], seed=42).get_data()
    b = simulate_recording(subjects[0], maze_saps[:10], seed=42).get_data()
    c = simulate_recording(subjects[0], maze_saps[:10], seed=43).get_data()
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_amplitudes_are_physiological(small_raw):
    """Band-passed EEG of a few to a few tens of µV; blinks make Fp larger than Pz."""
    data = filter_data(small_raw.get_data(), 125.0, PreprocessingSettings())
    rms = data.std(axis=1) * 1e6
    assert np.all(rms > 4) and np.all(rms < 40), rms
    names = small_raw.ch_names
    assert rms[names.index("Fp1")] > rms[names.index("Pz")]


def test_spectrum_has_alpha_and_mains(subjects, maze_saps):
    from scipy.signal import welch

    s = subjects[2]
    raw = simulate_recording(s, maze_saps, seed=1)
    f, p = welch(raw.get_data(picks=["O1"])[0], fs=125.0, nperseg=1024)
    band = (f > 6) & (f < 14)
    peak = f[band][np.argmax(p[band])]
    assert abs(peak - s.params.alpha_hz) < 1.0
    near = np.argmin(np.abs(f - s.params.mains_hz))
    assert p[near] > 3 * np.median(p[(f > 20) & (f < 45)])
    # 1/f: more power at 2 Hz than at 30 Hz
    assert p[np.argmin(np.abs(f - 2))] > 10 * p[np.argmin(np.abs(f - 30))]


def test_errp_waveform(sessions):
    """Error minus correct: fronto-central negativity ~250 ms, positivity ~300-450 ms."""
    from eeg.evaluation import grand_average

    ga = grand_average({s: {"maze": g["maze"]} for s, g in sessions.items()})
    maze = ga["per_game"]["maze"]
    neg, pos = maze["negative_peak"]["Fz"], maze["positive_peak"]["Cz"]
    assert 0.18 <= neg["latency"] <= 0.35 and neg["amplitude_uv"] < -3
    assert 0.28 <= pos["latency"] <= 0.55 and pos["amplitude_uv"] > 3


def test_perception_imperfect_and_graded(subjects):
    from games.observed_agent import observation_session

    saps = observation_session("maze", n_actions=400, seed=4)
    raw, truth = simulate_recording(subjects[0], saps, seed=3, return_truth=True)
    err = np.array([s.is_error for s in saps])
    hit, fa = truth["errp"][err].mean(), truth["errp"][~err].mean()
    assert 0.6 < hit < 1.0  # lapses happen
    assert 0.0 < fa < 0.2  # false alarms happen
    # graded salience: ErrP probabilities vary across SAPs; commission > omission on average
    sal = {
        o: [subjects[0].salience(s)[0] for s in saps if s.outcome == o]
        for o in ("commission", "omission")
    }
    assert np.mean(sal["commission"]) > np.mean(sal["omission"])
    assert np.std([subjects[0].salience(s)[0] for s in saps if s.is_error]) > 0.01


def test_salience_deterministic_per_sap(subjects):
    sap = SAP("maze", 0, 0, (2, 2), 1, (2, 3), "commission")
    assert subjects[0].salience(sap) == subjects[0].salience(dataclasses.replace(sap, episode=5))
    assert subjects[0].salience(sap) != subjects[1].salience(sap)


def test_unknown_outcome_and_missing_onset_rejected(subjects):
    with pytest.raises(ValueError, match="oracle"):
        subjects[0].salience(SAP("maze", 0, 0, (1, 1), 1, (1, 2), "unknown"))
    with pytest.raises(ValueError, match="onset"):
        simulate_recording(subjects[0], [SAP("maze", 0, 0, (1, 1), 1, (1, 2), "correct")])


def test_epoch_for_shape_and_determinism(subjects, maze_saps):
    s = subjects[0]
    a = s.epoch_for(maze_saps[0], np.random.default_rng(1))
    b = s.epoch_for(maze_saps[0], np.random.default_rng(1))
    c = s.epoch_for(maze_saps[0], np.random.default_rng(2))
    assert a.shape == (16, 101)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert s.epoch_for(maze_saps[0], np.random.default_rng(1), montage="cyton").shape == (8, 201)


def test_epoch_for_consistent_with_sessions(subjects, sessions):
    """A decoder trained on epochs cut from simulated sessions works on epoch_for epochs."""
    from sklearn.metrics import roc_auc_score

    from eeg.decoding import ErrPDecoder
    from games.observed_agent import observation_session

    s = subjects[0]
    train = sessions[s.subject_id]["maze"]
    model = ErrPDecoder().fit(train.X, train.y)
    saps = observation_session("maze", n_actions=200, seed=77)
    rng = np.random.default_rng(0)
    X = np.stack([s.epoch_for(sap, rng) for sap in saps])
    y = np.array([sap.is_error for sap in saps], dtype=int)
    auc_single = roc_auc_score(y, model.decision_function(X))
    # the same SAPs as a continuous session, for comparison
    ep = epochs_from_raw(simulate_recording(s, saps, seed=78))
    auc_session = roc_auc_score(ep.y, model.decision_function(ep.X))
    assert auc_single > 0.75 and auc_session > 0.75
    assert abs(auc_single - auc_session) < 0.12
    # same scale: per-channel RMS of the two kinds of epochs agree within 30 %
    ratio = X.std(axis=(0, 2)) / ep.X.std(axis=(0, 2))
    assert np.all((ratio > 0.7) & (ratio < 1.3)), ratio


def test_cohorts_seeded_and_calibrated():
    a, b = cohort(), cohort()
    assert [s.params for s in a] == [s.params for s in b]
    assert [s.subject_id for s in a] == ["S01", "S02", "S03", "S04", "S05"]
    levels, ok = snr_levels()
    assert ok and set(levels) == {"maze", "catch", "wobble"}
    for s in a:
        assert s.params.calibrated
        for g, lv in levels.items():
            assert s.params.snr_gain[g] == pytest.approx(lv * s.params.snr_factor)
    c12 = cohort12()
    assert tuple(s.subject_id for s in c12) == COHORT12_IDS
    assert len({s.params.seed for s in c12}) == 12
    assert cohort(3, seed=9)[0].params != a[0].params


def test_subject_json_round_trip(tmp_path, subjects):
    path = subjects[1].write_json(tmp_path / "s.json")
    back = SimulatedSubject.from_dict(json.loads(path.read_text()))
    assert back.params == subjects[1].params
    with pytest.raises(ValueError, match="unknown subject parameter"):
        SubjectParams.from_dict({**subjects[1].params.to_dict(), "bogus": 1})


def test_draw_is_deterministic_and_in_range():
    from eeg.simulate_params import POPULATION

    p = draw_subject_params("X", 5)
    assert p == draw_subject_params("X", 5)
    assert POPULATION.background_uv[0] <= p.background_uv <= POPULATION.background_uv[1]
    assert 0 < p.lapse_rate < 0.1 and 0 < p.false_alarm_rate < 0.1


def test_simulate_session_uses_observed_agent(subjects):
    raw, truth = simulate_session(subjects[3], "wobble", 30, seed=2, return_truth=True)
    saps = saps_from_raw(raw)
    assert len(saps) == 30 and saps[0].onset == pytest.approx(10.0)
    assert np.diff([s.onset for s in saps]) == pytest.approx(1.5)
    again = simulate_session(subjects[3], "wobble", 30, seed=2)
    np.testing.assert_array_equal(raw.get_data(), again.get_data())
    assert len(truth["errp"]) == 30 and truth["session"].channel_gain is not None
