"""Every writer/reader pair keeps the samples, channels, rate and every SAP marker."""

from __future__ import annotations

import numpy as np
import pytest

from eeg.io import read_recording, saps_from_raw, write_recording

# format -> (file name, tolerance in volts)
CASES = {
    "fif": ("s_raw.fif", 0.0),
    "edf": ("s.edf", 0.05e-6),  # 16-bit EDF
    "brainvision": ("s.vhdr", 5e-11),  # float32 µV (about 7 significant digits)
    "openvibe": ("s.csv", 1e-11),  # 6 decimals in µV
    "brainflow": ("s.csv", 1e-11),  # BrainFlow's DataFilter.write_file
}


@pytest.mark.parametrize("fmt", list(CASES))
def test_round_trip(tmp_path, small_raw, maze_saps, fmt):
    name, tol = CASES[fmt]
    path = write_recording(tmp_path / name, small_raw, fmt)
    raw = read_recording(path)
    assert raw.info["sfreq"] == small_raw.info["sfreq"]
    assert raw.ch_names == small_raw.ch_names
    n = small_raw.n_times
    assert raw.n_times == n  # (the EDF reader crops the export's padding of the last record)
    np.testing.assert_allclose(
        raw.get_data()[:, :n], small_raw.get_data(), rtol=0, atol=tol + 1e-15
    )
    saps = saps_from_raw(raw)
    assert saps == maze_saps  # every marker, same text (onset is not compared)
    onsets = np.array([s.onset for s in saps])
    expected = np.array([s.onset for s in maze_saps])
    assert np.all(np.abs(onsets - expected) <= 0.5 / 125 + 1e-9)  # sample-exact formats round
    assert list(raw.annotations.description) == list(small_raw.annotations.description)


def test_write_refuses_to_overwrite(tmp_path, small_raw):
    from eeg.io import RecordingError

    write_recording(tmp_path / "a_raw.fif", small_raw)
    with pytest.raises(RecordingError, match="exists"):
        write_recording(tmp_path / "a_raw.fif", small_raw)
    write_recording(tmp_path / "a_raw.fif", small_raw, overwrite=True)
    with pytest.raises(RecordingError, match="cannot infer the format"):
        write_recording(tmp_path / "a.xyz", small_raw)


def test_sidecars_written(tmp_path, small_raw):
    from eeg.markers import MarkerTable

    write_recording(tmp_path / "b.csv", small_raw, "openvibe")
    table = MarkerTable.read(tmp_path / "b.markers.json")
    assert len(table) == len(small_raw.annotations)
    write_recording(tmp_path / "c.vhdr", small_raw)
    assert (tmp_path / "c.vmrk").exists() and (tmp_path / "c.eeg").exists()
    markers = [
        line for line in (tmp_path / "c.vmrk").read_text().splitlines() if line.startswith("Mk")
    ]
    assert len(markers) == len(small_raw.annotations)
    assert not any("\\1" in line for line in markers)  # no comma needed escaping


def test_cropped_raw_onsets(small_raw):
    """Annotation onsets are relative to the first sample even after cropping."""
    from eeg.io import annotation_onsets

    cropped = small_raw.copy().crop(tmin=5.0)
    sap0 = saps_from_raw(cropped)[0]
    assert sap0.onset == pytest.approx(saps_from_raw(small_raw)[0].onset - 5.0)
    assert annotation_onsets(cropped)[0] == pytest.approx(sap0.onset)
