"""Feedback sources: query counting, the flip oracle, stored sessions, the EEG adapter."""

from __future__ import annotations

import numpy as np
import pytest

from games.sap import SAP
from rl.feedback import (
    FlipOracle,
    NoFeedback,
    SimulatedSubjectFeedback,
    StoredSessionFeedback,
    make_feedback,
    oracle_labels,
)
from rl.settings import FeedbackSettings


def _saps(n=200, seed=0):
    rng = np.random.default_rng(seed)
    outcomes = rng.choice(["correct", "commission", "omission"], size=n, p=[0.6, 0.3, 0.1])
    return [
        SAP("maze", 0, i, (1, int(i % 5)), int(i % 4), (1, int((i + 1) % 5)), str(o))
        for i, o in enumerate(outcomes)
    ]


def test_flip_oracle_has_the_requested_accuracy_and_counts_queries():
    saps = _saps(4000)
    oracle = FlipOracle(0.8, np.random.default_rng(1))
    labels = oracle.label(saps)
    assert oracle.n_queries == 4000
    accuracy = (labels == oracle_labels(saps)).mean()
    assert abs(accuracy - 0.8) < 0.03
    oracle.label(saps[:10])
    assert oracle.n_queries == 4010
    assert "oracle" in oracle.name  # never passed off as decoded EEG


def test_perfect_and_inverted_oracles():
    saps = _saps(100)
    truth = oracle_labels(saps)
    assert (FlipOracle(1.0, np.random.default_rng(0)).label(saps) == truth).all()
    assert (FlipOracle(0.0, np.random.default_rng(0)).label(saps) == 1 - truth).all()


def test_no_feedback_cannot_be_queried():
    with pytest.raises(RuntimeError):
        NoFeedback().label(_saps(1))


def test_stored_session_round_trip_and_lookup(tmp_path):
    saps = _saps(6)
    records = [(s, i % 2) for i, s in enumerate(saps)]
    records.append((saps[0], 1))  # shown twice, labelled 0 then 1
    source = StoredSessionFeedback(records, name="rig-01")
    path = source.write_json(tmp_path / "labels.json")
    loaded = StoredSessionFeedback.from_json(path)
    assert loaded.label([saps[0], saps[0], saps[0]]).tolist() == [0, 1, 0]  # cycles
    assert loaded.label([saps[3]]).tolist() == [1]
    assert loaded.n_queries == 4
    with pytest.raises(KeyError):
        loaded.label([SAP("maze", 0, 0, (9, 9), 0, (9, 9), "omission")])
    assert [len(t) for t in loaded.session_trajectories()] == [7]


class _FakeSubject:
    subject_id = "F01"

    def epoch_for(self, sap, rng, montage="cyton_daisy"):
        return np.full((2, 3), float(sap.is_error) + rng.normal(0, 0.5))


class _ThresholdDecoder:
    def predict(self, X):
        return (X.mean(axis=(1, 2)) > 0.5).astype(int)


def test_simulated_subject_feedback_decodes_one_epoch_per_query():
    saps = _saps(300)
    fb = SimulatedSubjectFeedback(_FakeSubject(), _ThresholdDecoder(), np.random.default_rng(0))
    labels = fb.label(saps)
    assert fb.n_queries == fb.n_epochs == 300
    acc = (labels == oracle_labels(saps)).mean()
    assert 0.75 < acc < 0.95  # a noisy observer, decoded


def test_fresh_epoch_bank_bounds_the_synthesis_but_not_the_queries():
    sap = _saps(1)[0]
    fb = SimulatedSubjectFeedback(
        _FakeSubject(), _ThresholdDecoder(), np.random.default_rng(0), fresh_epochs_per_pair=8
    )
    labels = fb.label([sap] * 100)
    assert fb.n_queries == 100
    assert fb.n_epochs == 8
    assert set(labels.tolist()) <= {0, 1}


def test_make_feedback_names_each_kind():
    rng = np.random.default_rng(0)
    assert isinstance(make_feedback(FeedbackSettings(), rng), NoFeedback)
    assert isinstance(
        make_feedback(FeedbackSettings(kind="flip_oracle", accuracy=0.7), rng), FlipOracle
    )


def test_simulated_subject_with_the_real_eeg_stack():
    pytest.importorskip("eeg.simulate")
    pytest.importorskip("pyriemann")
    from games.mcts import MCTSSettings, generate_trajectories

    settings = FeedbackSettings(kind="simulated_subject", subject="S01", decoder_actions=200)
    fb = make_feedback(settings, np.random.default_rng(0))
    saps = generate_trajectories(MCTSSettings(k=1, seed=0)).trajectories[0][:12]
    labels = fb.label(saps)
    assert labels.shape == (12,) and set(labels.tolist()) <= {0, 1}
    assert fb.n_queries == 12
