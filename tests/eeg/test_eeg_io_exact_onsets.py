"""Every writer and reader keeps every marker on its sample, at 256, 500 and 512 Hz.

Markers are put on random samples (seeded) of a recording built here; each format the
project writes is written and read back, and every marker must come back on its own sample
(within a hundredth of a sample: MNE holds onsets to the microsecond). XDF is read only
(ErrP Lab writes no XDF), so it has no round trip.
"""

from __future__ import annotations

import numpy as np
import pytest

from eeg.io import read_recording, write_recording

RATES = (256.0, 500.0, 512.0)

# BrainFlow's CSV carries no rate: a board of that rate writes and reads it
BRAINFLOW_BOARDS = {
    256.0: "CROWN_BOARD",
    500.0: "BIOLISTENER_BOARD",
    512.0: "ANT_NEURO_EE_430_BOARD",
}

FORMATS = {
    "fif": "s_raw.fif",
    "edf": "s.edf",
    "brainvision": "s.vhdr",
    "openvibe": "s.csv",
    "brainflow": "s.csv",
}

CHANNELS = ["Fz", "Cz", "Pz", "Oz", "C3", "C4", "P3", "P4"]


def _recording(sfreq: float, seed: int):
    """30 s of 8 channels at ``sfreq`` with 60 SAP markers on random samples: ``(raw, k)``."""
    from eeg.io._common import make_raw, set_annotations
    from eeg.markers import format_marker
    from games.observed_agent import observation_session

    texts = [format_marker(s) for s in observation_session("maze", n_actions=60, seed=seed)]
    rng = np.random.default_rng(seed)
    n = int(30 * sfreq)
    raw = make_raw(rng.normal(0.0, 10e-6, (len(CHANNELS), n)), sfreq, CHANNELS)
    samples = np.sort(rng.choice(np.arange(1, n - 1), len(texts), replace=False))
    set_annotations(raw, samples / sfreq, texts, "test")
    return raw, samples


def _read_samples(raw) -> np.ndarray:
    """Marker positions in (fractional) samples from the first sample."""
    return (np.asarray(raw.annotations.onset) - raw.first_time) * raw.info["sfreq"]


@pytest.mark.parametrize("sfreq", RATES)
@pytest.mark.parametrize("fmt", list(FORMATS))
def test_every_marker_on_its_sample(tmp_path, fmt, sfreq):
    raw, samples = _recording(sfreq, seed=int(sfreq))
    kwargs = {"board": BRAINFLOW_BOARDS[sfreq]} if fmt == "brainflow" else {}
    path = write_recording(tmp_path / FORMATS[fmt], raw, fmt, **kwargs)
    back = read_recording(path, **kwargs)
    assert back.info["sfreq"] == sfreq
    assert back.n_times == raw.n_times
    assert list(back.annotations.description) == list(raw.annotations.description)
    got = _read_samples(back)
    off = np.flatnonzero(np.round(got).astype(int) != samples)
    assert not len(off), f"{len(off)} of {len(samples)} markers moved at {sfreq:g} Hz"
    np.testing.assert_allclose(got, samples, rtol=0, atol=0.01)


@pytest.mark.parametrize("sfreq", (256.0, 512.0, 1024.0))
def test_mne_export_alone_moves_markers(tmp_path, sfreq):
    """What the BrainVision writer corrects: MNE's export truncates onsets, so markers land a
    sample early at these rates (if MNE ever rounds, this test says the fix can go)."""
    import mne

    raw, samples = _recording(sfreq, seed=7)
    mne.export.export_raw(tmp_path / "m.vhdr", raw, fmt="brainvision", verbose="error")
    back = mne.io.read_raw_brainvision(tmp_path / "m.vhdr", verbose="error")
    got = np.round(_read_samples(back)).astype(int)
    early = got == samples - 1
    assert early.any() and np.all(early | (got == samples))
    ours = read_recording(write_recording(tmp_path / "o.vhdr", raw, "brainvision"))
    assert np.array_equal(np.round(_read_samples(ours)).astype(int), samples)


@pytest.mark.parametrize("shift", (-0.49, -0.2, 0.3, 0.49))
def test_brainvision_writes_the_nearest_sample(tmp_path, shift):
    """An onset between samples goes to its nearest sample (rounded, never truncated)."""
    from eeg.io._common import set_annotations

    raw, samples = _recording(256.0, seed=3)
    set_annotations(raw, (samples + shift) / 256.0, list(raw.annotations.description), "t")
    back = read_recording(write_recording(tmp_path / "s.vhdr", raw, "brainvision"))
    assert np.array_equal(np.round(_read_samples(back)).astype(int), samples)
