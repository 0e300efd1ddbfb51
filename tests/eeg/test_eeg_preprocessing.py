"""Band-pass, epochs, baseline: one settings object for the offline and online paths."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import sosfiltfilt

from eeg.preprocessing import (
    PreprocessingError,
    PreprocessingSettings,
    bandpass_sos,
    epoch_window,
    epochs_from_raw,
    filter_data,
)


def test_filter_is_sosfiltfilt():
    x = np.random.default_rng(0).standard_normal((4, 900))
    s = PreprocessingSettings()
    np.testing.assert_allclose(
        filter_data(x, 125.0, s), sosfiltfilt(bandpass_sos(125.0, 0.5, 40.0, 4), x), atol=1e-14
    )
    with pytest.raises(PreprocessingError, match="too few"):
        filter_data(x[:, :20], 125.0, s)
    with pytest.raises(PreprocessingError, match="below Nyquist"):
        filter_data(x, 60.0, s)


def test_filter_passband():
    t = np.arange(2500) / 125.0
    s = PreprocessingSettings()
    for f, keep in ((5.0, True), (0.05, False), (55.0, False)):
        y = filter_data(np.sin(2 * np.pi * f * t), 125.0, s)[500:-500]
        ratio = y.std() / np.sin(2 * np.pi * f * t)[500:-500].std()
        assert (ratio > 0.9) if keep else (ratio < 0.1), (f, ratio)


def test_settings_validation_and_dict():
    with pytest.raises(PreprocessingError):
        PreprocessingSettings(l_freq=40, h_freq=0.5)
    with pytest.raises(PreprocessingError):
        PreprocessingSettings(tmin=0.8, tmax=0.0)
    s = PreprocessingSettings(reject_peak_to_peak=1e-4)
    assert PreprocessingSettings.from_dict(s.to_dict()) == s
    s = PreprocessingSettings(l_freq=1.0, h_freq=10.0, tmin=-0.1, tmax=0.6, baseline=None)
    assert PreprocessingSettings.from_dict(s.to_dict()) == s and s.window_start == -0.1


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"l_freq": float("nan")}, "l_freq must be finite"),
        ({"h_freq": "40"}, "h_freq must be a number"),
        ({"filter_order": 0}, "filter_order must be an integer 1-10"),
        ({"baseline": (0.0, -0.2)}, "baseline must be"),
        ({"baseline": (0.0,)}, "baseline must be"),
        ({"reject_peak_to_peak": -1.0}, "reject_peak_to_peak must be > 0"),
    ],
)
def test_settings_errors_name_the_setting(kw, message):
    with pytest.raises(PreprocessingError, match=message):
        PreprocessingSettings(**kw)
    with pytest.raises(PreprocessingError, match="unknown preprocessing setting.*band"):
        PreprocessingSettings.from_dict({"band": [1, 10]})


def test_band_window_baseline_and_channels_change_the_epochs(small_raw):
    default = epochs_from_raw(small_raw)
    s = PreprocessingSettings(l_freq=1.0, h_freq=10.0, tmin=-0.2, tmax=0.6, baseline=None)
    ep = epochs_from_raw(small_raw, s, picks=["Fz", "Cz"])
    assert ep.ch_names == ["Fz", "Cz"] and ep.X.shape[1:] == (2, 101)  # -0.2..0.6 s at 125 Hz
    assert ep.times[0] == pytest.approx(-0.2) and len(ep) == len(default)
    based = epochs_from_raw(small_raw, PreprocessingSettings(l_freq=1.0, h_freq=10.0, tmin=-0.2,
                            tmax=0.6, baseline=(-0.2, 0.0)), picks=["Fz", "Cz"])  # fmt: skip
    pre = based.times <= 0
    np.testing.assert_allclose(based.X[:, :, pre].mean(axis=2), 0.0, atol=1e-12)
    assert np.abs(ep.X[:, :, pre].mean(axis=2)).max() > 1e-7  # no baseline: not subtracted
    with pytest.raises(PreprocessingError, match="channels not in the recording: Oz9"):
        epochs_from_raw(small_raw, s, picks=["Fz", "Oz9"])


def test_epochs_from_raw(small_raw, maze_saps):
    ep = epochs_from_raw(small_raw)
    assert ep.X.shape == (len(maze_saps), 16, 101)
    assert ep.times[0] == 0.0 and ep.times[-1] == pytest.approx(0.8)
    assert ep.y.tolist() == [int(s.is_error) for s in maze_saps]
    # baseline: the mean of the 0.2 s before each onset is removed before cutting 0..0.8 s
    assert np.abs(ep.X).max() < 2e-4


def test_windows_outside_and_rejection_are_reported(small_raw):
    raw = small_raw.copy().crop(tmax=small_raw.times[-1] - 1.7)  # last SAP keeps 0.3 s of data
    ep = epochs_from_raw(raw)
    assert len(ep.dropped) == 1 and ep.dropped[0][1] == "epoch window outside the data"
    ep = epochs_from_raw(small_raw, PreprocessingSettings(reject_peak_to_peak=20e-6))
    assert all(r == "peak-to-peak above threshold" for _, r in ep.dropped)
    assert len(ep) + len(ep.dropped) == 40


def test_online_window_matches_offline(small_raw):
    """Filtering a padded window around one SAP gives (nearly) the offline epoch."""
    s = PreprocessingSettings()
    ep = epochs_from_raw(small_raw, s)
    data = small_raw.get_data()
    for k in (5, 20):
        onset = int(round(ep.saps[k].onset * 125))
        lo = onset - int(round((s.online_pad - s.window_start) * 125))
        hi = onset + int(round((s.tmax + s.online_pad) * 125)) + 1
        online = epoch_window(data[:, lo:hi], 125.0, onset - lo, s)
        err = np.abs(online - ep.X[k]).max() / np.abs(ep.X[k]).max()
        assert err < 0.05, err


# --------------------------------------------------------------------------- pooling epoch sets
def test_pooled_epoch_sets_keep_every_epoch_in_order(small_raw, maze_saps):
    from eeg.preprocessing import pool_epoch_sets

    first = epochs_from_raw(small_raw)
    crop = small_raw.copy().crop(tmax=small_raw.times[-1] - 1.7)
    second = epochs_from_raw(crop)
    pooled = pool_epoch_sets([first, second])
    assert pooled.X.shape == (len(first) + len(second), *first.X.shape[1:])
    np.testing.assert_array_equal(pooled.X[len(first) :], second.X)
    assert pooled.y.tolist() == first.y.tolist() + second.y.tolist()
    assert pooled.saps == first.saps + second.saps
    assert pooled.dropped == second.dropped  # the dropped SAP of the cropped copy is kept
    assert pooled.events is None and pooled.task is None
    assert pool_epoch_sets([first]) is first


@pytest.mark.parametrize(
    "change",
    [
        pytest.param(lambda raw: raw.copy().pick(raw.ch_names[:-1]), id="a channel fewer"),
        pytest.param(
            lambda raw: raw.copy().reorder_channels(raw.ch_names[::-1]), id="channel order"
        ),
        pytest.param(lambda raw: raw.copy().resample(128), id="sampling rate"),
    ],
)
def test_epoch_sets_of_other_channels_or_rates_are_not_pooled(small_raw, change):
    from eeg.preprocessing import EpochSetMismatch, pool_epoch_sets

    first = epochs_from_raw(small_raw)
    other = epochs_from_raw(change(small_raw))
    other.source = "other.fif"
    with pytest.raises(EpochSetMismatch, match="other.fif: channels / sampling rate / window") as e:
        pool_epoch_sets([first, other])
    assert e.value.first is first and e.value.other is other


def test_epoch_sets_of_other_windows_are_not_pooled(small_raw):
    from eeg.preprocessing import EpochSetMismatch, pool_epoch_sets

    first = epochs_from_raw(small_raw)
    longer = epochs_from_raw(small_raw, PreprocessingSettings(tmax=1.0))
    with pytest.raises(EpochSetMismatch):
        pool_epoch_sets([first, longer])
    with pytest.raises(ValueError, match="at least one"):
        pool_epoch_sets([])
