"""The authors' decoder (eeg.authors_decoder): their epochs, their rejection, their pipeline."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from eeg.authors_decoder import AuthorsDecoder, authors_epochs
from eeg.simulate import cohort, simulate_session


@pytest.fixture(scope="module")
def sessions():
    subject = cohort()[0]
    return simulate_session(subject, "catch", 240, seed=1), simulate_session(
        subject, "maze", 240, seed=2
    )


def test_epochs_are_their_window_one_sample_before_the_baseline_to_0_8_s(sessions):
    catch, _ = sessions
    epochs = authors_epochs(catch)
    assert epochs.X.shape[1:] == (16, 1 + 25 + 100)
    assert epochs.times[0] == pytest.approx(-26 / 125) and epochs.times[-1] == pytest.approx(
        99 / 125
    )
    assert len(epochs) + len(epochs.dropped) == 240


def test_an_adjacent_sample_jump_over_75_uv_rejects_the_epoch(sessions):
    catch, _ = sessions
    clean = authors_epochs(catch)
    spiky = catch.copy()
    data = spiky.get_data()
    first = clean.saps[0]
    sample = int(round(first.onset * 125)) + 40
    data[3, sample] += 400e-6  # one 400 uV spike on one channel, 0.3 s after the action
    spiky._data = data
    rejected = authors_epochs(spiky)
    assert len(rejected) < len(clean)
    assert any(s.onset == first.onset for s, _ in rejected.dropped)
    assert all("artefact" in why or "outside" in why for _, why in rejected.dropped)


def test_the_decoder_transfers_from_catch_to_maze_and_is_deterministic(sessions):
    catch, maze = sessions
    train, test = authors_epochs(catch), authors_epochs(maze)
    a = AuthorsDecoder().fit(train.X, train.y)
    b = AuthorsDecoder().fit(train.X, train.y)
    scores = a.decision_function(test.X)
    assert np.array_equal(scores, b.decision_function(test.X))
    assert roc_auc_score(test.y, scores) > 0.65
    assert set(a.predict(test.X)) <= {0, 1}
    assert a.predict_proba(test.X).shape == (len(test), 2)


def test_bad_input_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="two classes"):
        AuthorsDecoder().fit(np.zeros((4, 16, 126)), np.zeros(4, int))
    with pytest.raises(ValueError, match="n_epochs, n_channels, n_times"):
        AuthorsDecoder().fit(np.zeros((4, 126)), np.array([0, 1, 0, 1]))
