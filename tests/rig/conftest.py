"""Fixtures shared by the rig tests."""

from __future__ import annotations

import pytest

from eeg.decoding import ErrPDecoder
from eeg.models import save_model
from eeg.preprocessing import epochs_from_raw
from eeg.simulate import cohort, simulate_session


@pytest.fixture(scope="session")
def model_path(tmp_path_factory):
    """S02's decoder model file, trained on a simulated Catch session (the zero-shot set-up:
    the rig tests decode Maze sessions with it)."""
    raw = simulate_session(cohort(5)[1], "catch", 240, seed=0)
    epochs = epochs_from_raw(raw)
    known = epochs.y >= 0
    path = tmp_path_factory.mktemp("model") / "decoder-S02-catch.errp.npz"
    save_model(
        path,
        ErrPDecoder().fit(epochs.X[known], epochs.y[known]),
        ch_names=epochs.ch_names,
        sfreq=epochs.sfreq,
    )
    return path


@pytest.fixture(scope="session")
def model(model_path):
    """:data:`model_path` loaded for online decoding."""
    from rig.model_source import load_online_model

    return load_online_model(model_path)
