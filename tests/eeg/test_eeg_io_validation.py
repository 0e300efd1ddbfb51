"""Readers fail with RecordingError naming the file and the problem; no marker is lost."""

from __future__ import annotations

import mne
import numpy as np
import pytest

from eeg.io import RecordingError, read_recording, validate_raw, write_recording
from eeg.markers import format_marker
from games.sap import SAP


def _raw(n=1250, sfreq=125.0, markers=(), data=None):
    info = mne.create_info(["Fz", "Cz", "Pz"], sfreq, "eeg")
    x = np.random.default_rng(0).standard_normal((3, n)) * 1e-5 if data is None else data
    raw = mne.io.RawArray(x, info, verbose="error")
    if markers:
        onsets, texts = zip(*markers, strict=True)
        raw.set_annotations(mne.Annotations(list(onsets), [0] * len(onsets), list(texts)))
    return raw


def _m(ep, step, game="maze"):
    return format_marker(SAP(game, ep, step, (1, 1), 1, (1, 2), "correct"))


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(RecordingError) as exc:
        read_recording(tmp_path / "missing.fif")
    assert exc.value.problem == "no such file" and "missing.fif" in str(exc.value)
    (tmp_path / "x.abc").write_text("x")
    with pytest.raises(RecordingError, match="unknown recording format"):
        read_recording(tmp_path / "x.abc")
    (tmp_path / "empty_raw.fif").write_bytes(b"")
    with pytest.raises(RecordingError, match="empty file"):
        read_recording(tmp_path / "empty_raw.fif")
    (tmp_path / "junk_raw.fif").write_bytes(b"not a fif file at all" * 10)
    with pytest.raises(RecordingError, match="cannot read FIF"):
        read_recording(tmp_path / "junk_raw.fif")


def test_nan_samples():
    x = np.zeros((3, 500))
    x[1, 250] = np.nan
    with pytest.raises(RecordingError, match=r"NaN/infinite sample\(s\), first on Cz at 2.000 s"):
        validate_raw(_raw(500, data=x))


def test_units_not_volts():
    with pytest.raises(RecordingError, match="units are not volts"):
        validate_raw(_raw(data=np.full((3, 1250), 20.0)))


def test_marker_outside_duplicate_order_and_malformed():
    from eeg.io._common import set_annotations

    # MNE would silently omit an annotation outside the data; our readers fail instead
    with pytest.raises(RecordingError, match=r"outside the data \(0-10.000 s\)"):
        set_annotations(_raw(), [2.0, 12.0], [_m(0, 0), _m(0, 1)], "x.csv")
    with pytest.raises(RecordingError, match="duplicate SAP marker game=maze ep=0 step=0"):
        validate_raw(_raw(markers=[(2.0, _m(0, 0)), (3.0, _m(0, 0))]))
    with pytest.raises(RecordingError, match="out of order"):
        validate_raw(_raw(markers=[(2.0, _m(0, 1)), (3.0, _m(0, 0))]))
    with pytest.raises(RecordingError, match="bad SAP marker at 2.000 s: missing field"):
        validate_raw(_raw(markers=[(2.0, "sap/v1 game=maze ep=0")]))
    with pytest.raises(RecordingError, match="no SAP marker"):
        validate_raw(_raw(markers=[(1.0, "BAD_blink")]), require_markers=True)
    # other annotations are kept and are not errors
    raw = validate_raw(_raw(markers=[(1.0, "BAD_blink"), (2.0, _m(0, 0))]))
    assert list(raw.annotations.description) == ["BAD_blink", _m(0, 0)]


def test_no_eeg_channel():
    info = mne.create_info(["A", "B", "C"], 125.0, "misc")
    with pytest.raises(RecordingError, match="no EEG channel"):
        validate_raw(mne.io.RawArray(np.zeros((3, 100)), info, verbose="error"))


def test_truncated_edf(tmp_path, small_raw):
    path = write_recording(tmp_path / "t.edf", small_raw)
    data = path.read_bytes()
    cut = tmp_path / "cut.edf"
    cut.write_bytes(data[: len(data) - 5000])
    with pytest.raises(RecordingError) as exc:
        read_recording(cut)
    assert "truncated: header declares" in exc.value.problem and "cut.edf" in str(exc.value)
    (tmp_path / "h.edf").write_bytes(data[:100])
    with pytest.raises(RecordingError, match="truncated header"):
        read_recording(tmp_path / "h.edf")
    (tmp_path / "n.edf").write_bytes(b"1" * 300)
    with pytest.raises(RecordingError, match="not an EDF/BDF file"):
        read_recording(tmp_path / "n.edf")


def test_truncated_brainvision(tmp_path, small_raw):
    vhdr = write_recording(tmp_path / "t.vhdr", small_raw)
    eeg = tmp_path / "t.eeg"
    eeg.write_bytes(eeg.read_bytes()[:-6])
    with pytest.raises(RecordingError, match="not a whole number of 16-channel samples"):
        read_recording(vhdr)
    eeg.unlink()
    with pytest.raises(RecordingError, match="data file t.eeg is missing"):
        read_recording(vhdr)


def test_brainvision_marker_outside_data(tmp_path, small_raw):
    vhdr = write_recording(tmp_path / "t.vhdr", small_raw)
    vmrk = tmp_path / "t.vmrk"
    lines = vmrk.read_text().splitlines()
    last = lines[-1].split(",")
    last[2] = str(small_raw.n_times + 500)
    lines[-1] = ",".join(last)
    vmrk.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match="outside the data"):
        read_recording(vhdr)


def test_openvibe_csv_errors(tmp_path, small_raw):
    bad = tmp_path / "bad.csv"
    bad.write_text("Time:125Hz,Epoch,Fz,Event Id\n")
    with pytest.raises(RecordingError, match="not an OpenViBE CSV"):
        read_recording(bad)
    path = write_recording(tmp_path / "o.csv", small_raw, "openvibe")
    lines = path.read_text().splitlines()
    # lost lines in the middle: the time column jumps
    gap = tmp_path / "gap.csv"
    gap.write_text("\n".join(lines[:1000] + lines[1010:]) + "\n")
    (tmp_path / "gap.markers.json").write_text((tmp_path / "o.markers.json").read_text())
    with pytest.raises(RecordingError, match="irregular step"):
        read_recording(gap)
    # a truncated last line
    trunc = tmp_path / "trunc.csv"
    trunc.write_text("\n".join(lines[:-1] + [lines[-1][:20]]) + "\n")
    with pytest.raises(RecordingError, match="fields, the header"):
        read_recording(trunc)
