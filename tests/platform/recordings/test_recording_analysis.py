"""The session page's analysis functions (recordings.analysis), on simulated sessions."""

import numpy as np
import pytest

from recordings import analysis


@pytest.fixture(scope="module")
def raw():
    from eeg.simulate import cohort, simulate_session

    return simulate_session(cohort(5)[0], "maze", 40, seed=8)


@pytest.mark.parametrize(
    "names, used, says",
    [
        (["Fz", "FCz", "Cz", "FC1", "FC2", "C3", "Pz"], ["Fz", "FCz", "Cz", "FC1", "FC2"], ""),
        (["Pz", "Cz", "Fz", "C3", "C4"], ["Fz", "Cz"], "FCz, FC1, FC2 not in this recording"),
        (["fz", "CZ", "Pz"], ["fz", "CZ"], "not in this recording"),  # any case, as spelled
        (["F3", "F4", "C3", "C4", "Pz"], ["F3", "F4", "C3", "C4"], "symmetric pairs"),
        (["C3", "F4", "Pz"], [], "nor a symmetric pair"),  # never C3 without C4
    ],
)
def test_the_fronto_central_mean_is_symmetric_and_says_what_it_used(names, used, says):
    picks, note = analysis.frontocentral(names)
    assert picks == used and says in note
    if used:
        assert note.startswith(f"mean of {', '.join(used)}")


def test_the_averages_are_split_by_outcome_and_equal_a_direct_computation(raw):
    from eeg.preprocessing import PreprocessingSettings, epochs_from_raw

    erp = analysis.erp_with_bands(raw)
    assert erp["channels"] == ["Fz", "Cz"] and "FCz" in erp["note"]
    epochs = epochs_from_raw(raw, PreprocessingSettings(tmin=-0.2, tmax=0.8), picks=["Fz", "Cz"])
    outcomes = np.array([s.outcome for s in epochs.saps])
    X = epochs.X.mean(axis=1) * 1e6
    for name in ("commission", "omission", "correct"):
        rows = X[outcomes == name]
        assert erp["counts"][name] == len(rows) > 0
        c = erp["classes"][name]
        assert np.allclose(c["mean_uv"], rows.mean(axis=0), atol=1e-3)
        if len(rows) > 1:
            sem = rows.std(axis=0, ddof=1) / np.sqrt(len(rows))
            assert np.allclose(c["ci_uv"], 1.96 * sem, atol=1e-3)
    correct = X[outcomes == "correct"].mean(axis=0)
    for name in ("commission", "omission"):
        expected = X[outcomes == name].mean(axis=0) - correct
        assert np.allclose(erp["differences"][name], expected, atol=2e-3)
    assert erp["n_error"] == erp["counts"]["commission"] + erp["counts"]["omission"]
    assert len(erp["times_ms"]) == len(epochs.times) and erp["times_ms"][0] == -200.0
    one = analysis.erp_with_bands(raw, "Cz")
    assert one["channels"] == ["Cz"] and one["note"] == "channel Cz"


def test_a_session_without_omissions_shows_what_it_has():
    from eeg.simulate import cohort, simulate_session

    raw = simulate_session(cohort(5)[1], "maze", 30, seed=11)
    erp = analysis.erp_with_bands(raw)
    present = {name for name, n in erp["counts"].items() if n}
    assert set(erp["classes"]) == present
    assert set(erp["differences"]) == present - {"correct"}


def test_the_spectrum_at_the_fronto_central_mean_is_the_mean_power_of_its_channels(raw):
    spectrum = analysis.power_spectrum(raw)
    assert spectrum["channel"] == "fronto-central mean" and "Fz, Cz" in spectrum["note"]
    power = (10 ** (np.array(spectrum["by_channel"]["Fz"]) / 10)
             + 10 ** (np.array(spectrum["by_channel"]["Cz"]) / 10)) / 2  # fmt: skip
    assert np.allclose(spectrum["channel_db"], 10 * np.log10(power), atol=0.01)
    pz = analysis.spectrum_at(spectrum, "Pz")
    assert pz["channel"] == "Pz" and pz["channel_db"] == spectrum["by_channel"]["Pz"]
    only_pz = analysis.spectrum_at({**spectrum, "by_channel": {"Pz": [1.0], "O1": [2.0]}}, None)
    assert only_pz["channel"] == "Pz" and "Pz shown" in only_pz["note"]


def test_the_spectrum_read_a_few_channels_at_a_time_equals_the_spectrum_of_all(raw, monkeypatch):
    monkeypatch.setattr(analysis, "SPECTRUM_CHANNELS_AT_ONCE", 64)
    whole = analysis.power_spectrum(raw, "Cz")
    monkeypatch.setattr(analysis, "SPECTRUM_CHANNELS_AT_ONCE", 3)
    assert analysis.power_spectrum(raw, "Cz") == whole


def test_the_topography_of_any_window_is_errors_minus_correct_per_channel(raw):
    from eeg.preprocessing import PreprocessingSettings, epochs_from_raw

    data = analysis.topography_data(raw)
    assert set(data["names"]) == set(raw.ch_names)
    assert all(x * x + y * y <= 1.0 for x, y in data["xy"])
    assert data["times_ms"][:2] == [-200.0, -180.0] and data["times_ms"][-1] == 800.0
    topo = analysis.topography_at(data, 250, 450)
    epochs = epochs_from_raw(raw, PreprocessingSettings(tmin=-0.2, tmax=0.8), picks=data["names"])
    outcomes = np.array([s.outcome for s in epochs.saps])
    errors = np.isin(outcomes, ["commission", "omission"])
    # 20 ms bins centred every 20 ms from -200 ms: the window takes the centres 260..440 ms,
    # each the mean of the samples nearest it
    centre = np.rint(epochs.times * 1000 / 20) * 20
    chosen = list(range(260, 441, 20))
    assert topo["n_times"] == len(chosen)

    def in_window(rows):
        return np.mean([rows[:, centre == c].mean(axis=1) for c in chosen], axis=0) * 1e6

    correct = epochs.X[outcomes == "correct"].mean(axis=0)
    expected = in_window(epochs.X[errors].mean(axis=0) - correct)
    assert np.allclose([p["uv"] for p in topo["points"]], expected, atol=0.02)
    assert topo["n_error"] == errors.sum() and topo["n_correct"] == (outcomes == "correct").sum()
    grid = np.array(topo["grid"], dtype=float)
    inside = ~np.isnan(grid)
    assert inside.sum() > 0.7 * grid.size * np.pi / 4
    values = [p["uv"] for p in topo["points"]]
    assert min(values) - 1e-3 <= grid[inside].min() and grid[inside].max() <= max(values) + 1e-3
    with pytest.raises(ValueError, match="no time point"):
        analysis.topography_at(data, 301, 302)
    for name in ("commission", "omission"):
        one = analysis.topography_at(data, 250, 450, errors=name)
        expected = in_window(epochs.X[outcomes == name].mean(axis=0) - correct)
        assert np.allclose([p["uv"] for p in one["points"]], expected, atol=0.02)
        assert one["n_error"] == (outcomes == name).sum() and one["errors"] == name
    without = {**data, "classes": {k: v for k, v in data["classes"].items() if k != "omission"}}
    with pytest.raises(ValueError, match="no omission error"):
        analysis.topography_at(without, 250, 450, errors="omission")


def test_the_raw_window_filters_as_asked_and_says_so(raw):
    window = analysis.raw_window(raw, 1e9)  # past the end: the last page
    assert window["start_s"] == window["duration_s"] - window["span_s"]
    assert len(window["times"]) <= 800 and len(window["channels"]) == 16
    assert window["filter"] == "high-pass 1 Hz"
    band = analysis.raw_window(raw, 5.0, filter_key="1-40")
    assert band["filter"] == "band-pass 1–40 Hz"
    off = analysis.raw_window(raw, 5.0, filter_key="off")
    assert all(abs(np.median(c["uv"])) < 5 for c in off["channels"])  # centred, not scaled
    from eeg.simulate import cohort, simulate_session

    slow = simulate_session(cohort(5)[0], "maze", 10, seed=8).resample(64.0)
    low = analysis.raw_window(slow, 0.0, filter_key="1-40")
    assert low["filter"].startswith("high-pass 1 Hz") and "Nyquist" in low["filter"]


def test_channel_quality_of_a_recording_and_of_an_old_report(raw):
    quality = analysis.channel_quality(raw)
    assert len(quality["rows"]) == 16 and quality["line_freq"] in (50.0, 60.0)
    assert all(r["reason"] == "" for r in quality["rows"] if r["verdict"] == "ok")
    old = {"channel_quality": [{"channel": r["channel"], "std_uv": r["std_uv"], "verdict": "ok"}
                               for r in quality["rows"]]}  # fmt: skip
    old["channel_quality"][2]["std_uv"] *= 5
    again = analysis.quality_of(old)
    assert again["rows"][2]["verdict"] == "noisy" and "not measured" in again["note"]
    assert analysis.quality_of({"channel_quality": quality["rows"]})["rows"] == quality["rows"]


@pytest.mark.parametrize(
    "file_format, head, label",
    [
        ("csv", b"Time:250Hz,Epoch,Fz", "OpenViBE CSV"),
        ("csv", b"0\t1.0\t2.0", "BrainFlow CSV"),
        ("csv", None, "CSV (dialect unknown)"),
        ("fif", None, "FIF"),
        ("brainvision", None, "BrainVision"),
        ("weird", None, "WEIRD"),
    ],
)
def test_the_format_is_named_as_people_call_it(file_format, head, label):
    assert analysis.format_label(file_format, head) == label


def test_a_trace_never_leaves_its_lane_and_the_scale_is_the_one_given():
    import re

    from recordings.session_svg import nice_scale, traces

    times = [i / 10 for i in range(101)]
    channels = [
        {"name": "Fp1", "uv": [(-1) ** i * 500.0 for i in range(101)]},  # far beyond ±25 µV
        {"name": "Fz", "uv": [10.0 * ((i % 7) - 3) / 3 for i in range(101)]},
    ]
    svg = str(
        traces(times, channels, [{"t": 5.0, "outcome": "omission"}], lane_uv=50, row_height=30)
    )
    assert 'data-lane-uv="50"' in svg and ">50 µV</text>" in svg and ">1 s</text>" in svg
    top = 8  # the traces' top margin
    for row, name in enumerate(("Fp1", "Fz")):
        points = re.search(
            rf'points="([^"]+)" fill="none" stroke="#1d2330" stroke-width="0.8" data-channel="{name}"',
            svg,
        )
        ys = [float(p.split(",")[1]) for p in points.group(1).split()]
        assert top + 30 * row <= min(ys) and max(ys) <= top + 30 * (row + 1)  # within its lane
    assert 'data-channel="Fp1" data-clipped="101"' in svg and "✂ Fp1" in svg
    assert 'data-channel="Fz" data-clipped="0"' in svg and "✂ Fz" not in svg
    assert [nice_scale(v) for v in (0.5, 7, 50, 51, 1e9)] == [1, 10, 50, 100, 5000]


def test_the_topomap_colour_bar_is_symmetric_about_zero_and_every_text_is_11_px_or_more():
    import re

    from recordings.session_svg import topomap

    topo = {
        "points": [
            {"name": "Cz", "x": 0, "y": 0, "uv": -3.0},
            {"name": "Fz", "x": 0, "y": 0.4, "uv": 1.5},
        ],
        "grid": [[None, -3.0], [1.5, 0.0]],
        "centres": [-0.5, 0.5],
    }
    svg = str(topomap(topo, title="errors − correct"))
    ticks = re.findall(r'class="colour-bar-tick">([^<]+)<', svg)
    assert ticks == ["+3.00", "+0.00", "-3.00"]
    assert all(float(size) >= 11 for size in re.findall(r'font-size="([0-9.]+)"', svg))
    assert 'data-name="Cz" data-uv="-3.000"' in svg and "errors − correct" in svg
