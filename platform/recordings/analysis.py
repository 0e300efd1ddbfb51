"""What the session page shows, computed once at upload: channel quality, marker timeline,
error-minus-correct average. Pure functions of an MNE ``Raw`` (no Django)."""

from __future__ import annotations

import numpy as np

FLAT_VOLTS = 0.5e-6
"""A channel whose standard deviation is below 0.5 µV carries no EEG (disconnected / flat)."""
NOISY_FACTOR = 5.0
"""A channel whose robust amplitude is this many times the montage median is noisy."""
FRONTOCENTRAL = ("FCz", "Cz", "Fz", "FC1", "FC2", "C3", "C4", "F3", "F4")
"""Channels averaged for the ErrP waveform, where the error negativity is largest; the first
ones present are used."""


def channel_quality(raw) -> list[dict]:
    """Per-channel standard deviation (µV) and a ``flat`` / ``noisy`` / ``ok`` verdict.

    Amplitudes are measured after a 1 Hz high-pass so slow drift does not count as noise.
    """
    import mne

    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    data = raw.get_data(picks=picks)
    data = mne.filter.filter_data(data, raw.info["sfreq"], 1.0, None, verbose="error")
    std = data.std(axis=1)
    median = float(np.median(std)) or 1e-12
    rows = []
    for index, value in zip(picks, std, strict=True):
        verdict = (
            "flat" if value < FLAT_VOLTS else "noisy" if value > NOISY_FACTOR * median else "ok"
        )
        rows.append(
            {
                "channel": raw.ch_names[index],
                "std_uv": round(float(value) * 1e6, 2),
                "verdict": verdict,
            }
        )
    return rows


def marker_timeline(saps) -> list[dict]:
    """``[{t, outcome}]`` per SAP, for the timeline strip of the session page."""
    return [{"t": round(float(s.onset), 3), "outcome": s.outcome} for s in saps]


def error_minus_correct(raw) -> dict | None:
    """Grand averages of error and correct epochs at fronto-central channels, in µV.

    Returns None when the session lacks either class. Uses the decoder's own preprocessing
    (band-pass 0.5-40 Hz, 0.2 s baseline) so the page shows what the decoder sees.
    """
    from eeg.preprocessing import PreprocessingSettings, epochs_from_raw

    present = [name for name in FRONTOCENTRAL if name in raw.ch_names][:3]
    if not present:
        return None
    settings = PreprocessingSettings(tmin=-0.2, tmax=0.8)
    epochs = epochs_from_raw(raw, settings, picks=present)
    y = np.asarray(epochs.y)
    if not (y == 1).any() or not (y == 0).any():
        return None
    X = epochs.X.mean(axis=1) * 1e6  # mean over the chosen channels, µV
    error, correct = X[y == 1].mean(axis=0), X[y == 0].mean(axis=0)
    return {
        "channels": present,
        "times_ms": [round(float(t) * 1000, 1) for t in epochs.times],
        "error_uv": [round(float(v), 3) for v in error],
        "correct_uv": [round(float(v), 3) for v in correct],
        "difference_uv": [round(float(v), 3) for v in error - correct],
        "n_error": int((y == 1).sum()),
        "n_correct": int((y == 0).sum()),
    }
