"""The session fingerprint (recordings.fingerprint): copies within the writers' resolution
are one session, other sessions of the same montage are not."""

from __future__ import annotations

import mne
import numpy as np
import pytest

from recordings.fingerprint import QUANTUM_V, compute, fingerprint_key, same_session

SFREQ = 250.0
NAMES = ["Fz", "Cz", "Pz", "FCz"]


def _raw(data: np.ndarray) -> mne.io.RawArray:
    info = mne.create_info(NAMES, SFREQ, "eeg")
    return mne.io.RawArray(data, info, verbose="error")


@pytest.fixture(scope="module")
def signal():
    return np.random.default_rng(0).normal(0, 20e-6, (len(NAMES), int(SFREQ * 120)))


EVENTS = [2.0 + 1.5 * k for k in range(60)]


def test_a_copy_rounded_by_a_writer_is_the_same_session(signal):
    key, a = compute(_raw(signal), EVENTS)
    rounded = np.round(signal / QUANTUM_V) * QUANTUM_V  # BrainVision's 0.1 uV steps
    key2, b = compute(_raw(rounded + 0.4 * QUANTUM_V), EVENTS)
    assert key == key2 and same_session(a, b, SFREQ)


def test_padding_at_the_end_and_markers_one_sample_early_are_tolerated(signal):
    _, a = compute(_raw(signal), EVENTS)
    padded = np.concatenate([signal, np.zeros((len(NAMES), int(SFREQ * 1)))], axis=1)
    _, b = compute(_raw(padded), [t - 1 / SFREQ for t in EVENTS])
    assert same_session(a, b, SFREQ)


def test_channel_order_and_case_do_not_matter_for_the_key():
    assert fingerprint_key(SFREQ, NAMES) == fingerprint_key(SFREQ, [n.upper() for n in NAMES[::-1]])
    assert fingerprint_key(SFREQ, NAMES) != fingerprint_key(256.0, NAMES)
    assert fingerprint_key(SFREQ, NAMES) != fingerprint_key(SFREQ, NAMES[:3])


@pytest.mark.parametrize(
    "change",
    [
        lambda x, e: (np.random.default_rng(1).normal(0, 20e-6, x.shape), e),  # another session
        lambda x, e: (x + 1e-6, e),  # shifted by 1 uV everywhere: not within resolution
        lambda x, e: (x, [t + 0.2 for t in e]),  # the same data, events elsewhere
        lambda x, e: (x, e[:30]),  # half the events
        lambda x, e: (x[:, : x.shape[1] // 2], e[:30]),  # a half: another length
    ],
    ids=["other-signals", "offset", "other-events", "fewer-events", "a-half"],
)
def test_what_differs_beyond_the_tolerances_is_another_session(signal, change):
    _, a = compute(_raw(signal), EVENTS)
    data, events = change(signal, EVENTS)
    _, b = compute(_raw(data), events)
    assert not same_session(a, b, SFREQ)


def test_malformed_or_empty_sketches_are_never_the_same():
    assert not same_session({}, {}, SFREQ)
    assert not same_session({"step": 1}, {"step": 2}, SFREQ)
