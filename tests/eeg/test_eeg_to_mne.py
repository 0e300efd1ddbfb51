"""Epochs as MNE's own object: ``EpochSet.to_mne()`` -> ``mne.EpochsArray`` with the SAP
fields as metadata, so MNE's selection, averaging and statistics work as they are."""

from __future__ import annotations

import mne
import numpy as np


def test_to_mne_keeps_data_times_channels_and_the_sap_fields(sessions):
    ep = sessions["S01"]["maze"]
    epochs = ep.to_mne()
    assert isinstance(epochs, mne.EpochsArray)
    np.testing.assert_array_equal(epochs.get_data(), ep.X)
    np.testing.assert_allclose(epochs.times, ep.times)
    assert epochs.ch_names == list(ep.ch_names) and epochs.info["sfreq"] == ep.sfreq
    meta = epochs.metadata
    assert list(meta.columns) == [
        "game", "episode", "step", "state", "action", "next_state", "outcome", "error", "onset",
    ]  # fmt: skip
    first = ep.saps[0]
    assert meta.iloc[0]["state"] == ":".join(map(str, first.state))
    assert meta.iloc[0]["action"] == first.action and meta.iloc[0]["outcome"] == first.outcome
    np.testing.assert_array_equal(meta["error"].to_numpy(), ep.y)


def test_metadata_queries_select_the_epochs_a_researcher_asks_for(sessions):
    ep = sessions["S02"]["maze"]
    epochs = ep.to_mne()
    commission = epochs["outcome == 'commission'"]
    expected = [i for i, s in enumerate(ep.saps) if s.outcome == "commission"]
    assert len(commission) == len(expected) > 0
    np.testing.assert_array_equal(commission.get_data(), ep.X[expected])
    errors = epochs["error == 1"].average()
    np.testing.assert_allclose(errors.data, ep.X[ep.y == 1].mean(axis=0))
    # event ids are the outcomes, with codes that are the same in every file
    assert set(epochs.event_id) <= set(ep.EVENT_CODES)
    assert all(epochs.event_id[k] == ep.EVENT_CODES[k] for k in epochs.event_id)
    assert len(epochs["correct"]) == sum(s.outcome == "correct" for s in ep.saps)


def test_event_samples_are_the_onsets(sessions):
    ep = sessions["S01"]["catch"]
    epochs = ep.to_mne()
    onsets = np.array([s.onset for s in ep.saps])
    np.testing.assert_array_equal(epochs.events[:, 0], np.round(onsets * ep.sfreq).astype(int))
