"""Channel quality by robust statistics across channels (eeg.quality)."""

import numpy as np
import pytest

from eeg.quality import (
    LINE_EXCESS_DB,
    channel_quality,
    judge,
    line_peak_db,
    robust_z,
)

SFREQ = 250.0


def _cap(n=16, seconds=20, seed=0):
    rng = np.random.default_rng(seed)
    # every channel about 10 µV, a little spread between them as on a real cap
    gains = rng.uniform(0.85, 1.15, n)[:, None]
    return rng.normal(0.0, 10.0, (n, int(seconds * SFREQ))) * gains


def _names(n):
    return [f"E{i}" for i in range(n)]


def test_a_channel_at_four_times_the_median_is_noisy_and_says_why():
    data = _cap()
    data[3] *= 4.0 * np.median(data.std(axis=1)) / data[3].std()
    rows = channel_quality(data, _names(16), SFREQ)["rows"]
    assert rows[3]["verdict"] == "noisy"
    assert rows[3]["reason"].startswith(f"SD {rows[3]['ratio']:.1f}× the median channel")
    assert 3.8 < rows[3]["ratio"] < 4.2
    assert [r["verdict"] for i, r in enumerate(rows) if i != 3] == ["ok"] * 15
    assert all(r["reason"] == "" for i, r in enumerate(rows) if i != 3)


def test_several_bad_channels_do_not_hide_each_other():
    """Three channels at 10x: with a mean and SD across channels they inflate the reference
    (the mean rises to about 2.7x a good channel); the median and MAD are unmoved."""
    data = _cap(seed=1)
    data[[0, 5, 9]] *= 10.0
    rows = channel_quality(data, _names(16), SFREQ)["rows"]
    assert [i for i, r in enumerate(rows) if r["verdict"] == "noisy"] == [0, 5, 9]
    sd = data.std(axis=1)
    mean_rule = [i for i, v in enumerate(sd) if v > sd.mean() + 3 * sd.std()]
    assert mean_rule == []  # what a mean/SD rule would have found: nothing


def test_flat_channels_absolutely_and_relative_to_the_cap():
    data = _cap(seed=2)
    data[1] *= 0.01  # 0.1 µV: no signal
    data[2] *= 0.07  # about 0.7 µV: a signal, but a fourteenth of the others
    rows = channel_quality(data, _names(16), SFREQ)["rows"]
    assert rows[1]["verdict"] == "flat" and "under 0.5 µV" in rows[1]["reason"]
    assert rows[2]["verdict"] == "flat" and "the median channel" in rows[2]["reason"]


def test_a_channel_with_mains_pickup_is_line_noise_the_others_not():
    data = _cap(seed=3)
    t = np.arange(data.shape[1]) / SFREQ
    data += 1.0 * np.sin(2 * np.pi * 50 * t)  # mains on every channel, a little
    data[7] += 30.0 * np.sin(2 * np.pi * 50 * t + 0.3)  # one loose electrode
    quality = channel_quality(data, _names(16), SFREQ)
    rows = quality["rows"]
    assert quality["line_freq"] == 50.0
    assert rows[7]["verdict"] in ("line noise", "noisy")
    assert "50 Hz peak" in rows[7]["reason"]
    assert rows[7]["line_db"] - quality["median_line_db"] >= LINE_EXCESS_DB
    assert [r["verdict"] for i, r in enumerate(rows) if i != 7] == ["ok"] * 15


def test_sixty_hertz_mains_is_found_and_a_low_rate_cannot_be_measured():
    data = _cap(seed=4)
    t = np.arange(data.shape[1]) / SFREQ
    data[2] += 20.0 * np.sin(2 * np.pi * 60 * t)
    freq, db = line_peak_db(data, SFREQ)
    assert freq == 60.0 and int(np.argmax(db)) == 2
    assert line_peak_db(data[:, ::3], SFREQ / 3) == (None, None)  # 83 Hz: 50 + 6 > Nyquist
    assert line_peak_db(data[:, :100], SFREQ) == (None, None)  # under a second


def test_robust_z_and_the_judge_of_stored_sds():
    assert robust_z([1, 1, 1, 1]).tolist() == [0, 0, 0, 0]
    z = robust_z([10, 11, 9, 10, 40])
    assert z[-1] > 20 and abs(z[0]) < 1
    rows = judge(["a", "b", "c", "d"], [10.0, 10.5, 9.5, 41.0])
    assert [r["verdict"] for r in rows] == ["ok", "ok", "ok", "noisy"]
    assert rows[0]["line_db"] is None  # not measured
    with pytest.raises(ValueError):
        judge(["a"], [1.0, 2.0])


def test_blinks_on_a_frontal_channel_do_not_make_it_noisy():
    """A few large, brief deflections raise the SD, not the robust amplitude the z uses."""
    data = _cap(seed=5)
    for start in range(500, data.shape[1], 1250):  # a 0.3 s, 150 µV blink every 5 s
        data[0, start : start + 75] += 150 * np.hanning(75)
    rows = channel_quality(data, _names(16), SFREQ)["rows"]
    assert rows[0]["ratio"] > 1.5 and rows[0]["verdict"] == "ok"


def test_no_channel_one_channel_and_an_all_flat_cap():
    empty = channel_quality(np.zeros((0, 1000)), [], SFREQ)
    assert empty == {"rows": [], "median_sd_uv": None, "line_freq": None, "median_line_db": None}
    one = channel_quality(_cap(1), ["Cz"], SFREQ)["rows"]
    assert [r["verdict"] for r in one] == ["ok"]
    flat = channel_quality(np.zeros((3, 5000)), ["a", "b", "c"], SFREQ)["rows"]
    assert [r["verdict"] for r in flat] == ["flat"] * 3
