"""Readers against files written by other tools: LabRecorder XDF, EDFlib/pyEDFlib EDF+/BDF,
BrainFlow's DataFilter.write_file (SYNTHETIC board), and OpenViBE's CSV layout."""

from __future__ import annotations

import time

import numpy as np
import pytest

from eeg.io import (
    RecordingError,
    read_brainflow_csv,
    read_openvibe_csv,
    read_recording,
    read_xdf,
    saps_from_raw,
)
from eeg.markers import MarkerTable, format_marker, pack_sap_code
from games.sap import SAP


# ----------------------------------------------------------------------------- XDF
def test_xdf_minimal_needs_units(data_dir):
    with pytest.raises(RecordingError, match="units are not declared"):
        read_xdf(data_dir / "xdf" / "minimal.xdf")


def test_xdf_minimal_exact_contents(data_dir):
    """README: 3 int16 channels, 9 samples at 10 Hz, 192/255/238 then 12..15 ramps; 9 markers."""
    raw = read_xdf(data_dir / "xdf" / "minimal.xdf", unit="uV", synchronize_clocks=False)
    assert raw.info["sfreq"] == 10.0 and raw.n_times == 9 and raw.ch_names == ["ch1", "ch2", "ch3"]
    np.testing.assert_allclose(raw.get_data()[:, 0] * 1e6, [192, 255, 238])
    np.testing.assert_allclose(raw.get_data()[0, 1:] * 1e6, [12, 13, 14, 15, 12, 13, 14, 15])
    desc = list(raw.annotations.description)
    assert desc[1:] == ["Hello", "World", "from", "LSL"] * 2
    assert desc[0].startswith("<?xml")  # the file's quirk: its first marker is an XML footer
    np.testing.assert_allclose(raw.annotations.onset, np.arange(9) / 10)
    assert saps_from_raw(raw) == []  # no SAP markers, nothing invented


def test_xdf_minimal_synchronised_marker_outside(data_dir):
    """With clock synchronisation the EEG moves 0.1 s earlier; the last marker (5.9 s) then
    lies after the last EEG sample (5.8 s): an error, not a silent drop."""
    with pytest.raises(RecordingError, match="1 marker.*outside the EEG data.*'LSL' at 5.900 s"):
        read_xdf(data_dir / "xdf" / "minimal.xdf", unit="uV")


def test_xdf_clock_resets(data_dir):
    path = data_dir / "xdf" / "clock_resets.xdf"
    with pytest.raises(RecordingError, match="time stamps jump"):
        read_xdf(path, unit="uV")
    with pytest.raises(RecordingError, match="effective sampling rate"):
        read_xdf(path, unit="uV", allow_gaps=True)
    raw = read_xdf(path, unit="uV", allow_gaps=True, sfreq="effective")
    assert raw.n_times == 27815 and len(raw.ch_names) == 8
    desc = list(raw.annotations.description)
    assert len(desc) == 175 and desc[:3] == ["XXX", "Test", "Blah"] and desc[-1] == "XXX"


def test_xdf_empty_streams(data_dir):
    path = data_dir / "xdf" / "empty_streams.xdf"
    with pytest.raises(RecordingError, match="no stream of type EEG"):
        read_xdf(path, unit="uV")
    with pytest.raises(RecordingError, match="has no samples"):
        read_xdf(path, unit="uV", eeg_stream="Empty data stream: test stream 0 counter")
    raw = read_xdf(path, unit="uV", eeg_stream="Data stream: test stream 0 counter")
    assert raw.n_times == 10 and raw.ch_names == ["ch:00"]
    np.testing.assert_allclose(raw.get_data()[0] * 1e6, np.arange(10))
    assert list(raw.annotations.description) == ['{"state": 2}']


# ----------------------------------------------------------------------------- EDF / BDF
def test_edf_test_generator(data_dir):
    raw = read_recording(data_dir / "edf" / "test_generator.edf")
    assert raw.info["sfreq"] == 200.0 and len(raw.ch_names) == 11 and raw.n_times == 120000
    assert list(raw.annotations.description) == ["Recording starts", "Recording ends"]
    # "sine 1 Hz" really is a 1 Hz sine in µV
    x = raw.get_data(picks=["sine 1 Hz"])[0]
    f = np.fft.rfftfreq(len(x), 1 / 200)[np.argmax(np.abs(np.fft.rfft(x)))]
    assert f == pytest.approx(1.0, abs=0.01)
    assert np.abs(x).max() < 1e-3


def test_edf_plus_subsecond_and_utf8(data_dir):
    raw = read_recording(data_dir / "edf" / "test_subsecond.edf")
    assert raw.ch_names == ["Fp1"] and raw.info["sfreq"] == 128.0
    assert list(raw.annotations.description)[:2] == ["XLSpike", "Clip Note"]
    assert raw.annotations.onset[0] == pytest.approx(1.951172)
    raw = read_recording(data_dir / "edf" / "test_utf8.edf")
    assert "中文测试八个字" in list(raw.annotations.description)


def test_bdf(data_dir):
    raw = read_recording(data_dir / "edf" / "test_generator_datarec_generator_2.bdf")
    assert raw.info["sfreq"] == 500.0 and len(raw.ch_names) == 5 and raw.n_times == 15000


# ----------------------------------------------------------------------------- BrainFlow
@pytest.fixture(scope="module")
def brainflow_file(tmp_path_factory):
    """A real recording from BrainFlow's SYNTHETIC board with three inserted markers,
    written by BrainFlow's own DataFilter.write_file."""
    from brainflow.board_shim import BoardIds, BoardShim, BrainFlowInputParams
    from brainflow.data_filter import DataFilter

    BoardShim.disable_board_logger()
    folder = tmp_path_factory.mktemp("bf")
    board = BoardShim(BoardIds.SYNTHETIC_BOARD.value, BrainFlowInputParams())
    board.prepare_session()
    try:
        board.start_stream()
        for code in (1, 2, 3):
            time.sleep(0.35)
            board.insert_marker(code)
        time.sleep(0.35)
        data = board.get_board_data()
        board.stop_stream()
    finally:
        board.release_session()
    path = folder / "synthetic.csv"
    DataFilter.write_file(data, str(path), "w")
    saps = [SAP("catch", 0, i, (i, 3, 4), 1, (i + 1, 3, 3), "correct") for i in range(3)]
    table = MarkerTable({i + 1: format_marker(s) for i, s in enumerate(saps)})
    return path, table, saps, data


def test_brainflow_synthetic_board(brainflow_file):
    path, table, saps, data = brainflow_file
    with pytest.raises(RecordingError, match="wrong board"):
        read_brainflow_csv(path)  # default board is the Cyton+Daisy (125 Hz)
    raw = read_brainflow_csv(path, board="SYNTHETIC_BOARD", markers=table)
    assert raw.info["sfreq"] == 250.0 and len(raw.ch_names) == 16 and raw.ch_names[0] == "Fz"
    assert raw.n_times == data.shape[1]
    np.testing.assert_allclose(raw.get_data()[0], data[1] * 1e-6)
    assert saps_from_raw(raw) == saps
    idx = np.flatnonzero(data[31])
    np.testing.assert_allclose([s.onset for s in saps_from_raw(raw)], idx / 250.0)


def test_brainflow_side_car_and_unknown_codes(brainflow_file, tmp_path):
    path, table, saps, _ = brainflow_file
    copy = tmp_path / "rec.csv"
    copy.write_bytes(path.read_bytes())
    # no table at all: codes are kept as code/<n>, never dropped
    raw = read_brainflow_csv(copy, board="SYNTHETIC_BOARD")
    assert list(raw.annotations.description) == ["code/1", "code/2", "code/3"]
    # a side-car next to the file is found
    table.write(tmp_path / "rec.markers.json")
    assert saps_from_raw(read_recording(copy, board="SYNTHETIC_BOARD")) == saps
    # a table that lacks a code fails
    with pytest.raises(RecordingError, match=r"not in the marker table: 3 \(x1\)"):
        read_brainflow_csv(copy, board="SYNTHETIC_BOARD", markers=MarkerTable({1: "a", 2: "b"}))


def test_brainflow_lost_packets(brainflow_file, tmp_path):
    path, table, *_ = brainflow_file
    lines = path.read_text().splitlines()
    cut = tmp_path / "lost.csv"
    cut.write_text("\n".join(lines[:20] + lines[25:]) + "\n")
    with pytest.raises(RecordingError, match="package-counter jump"):
        read_brainflow_csv(cut, board="SYNTHETIC_BOARD", markers=table)


# ----------------------------------------------------------------------------- OpenViBE
OV_SAMPLE = """Time:8Hz,Epoch,Fz,Cz,Event Id,Event Date,Event Duration
0.000000,0,1.5,2.5,32769,0.000000,0
0.125000,0,1.0,2.0,,,
0.250000,0,0.5,1.5,{c1}:{c2},0.250000:0.250000,0:0
0.375000,0,0.0,1.0,,,
0.500000,1,-0.5,0.5,33025,0.500000,0
0.625000,1,-1.0,0.0,,,
"""


def test_openvibe_layout(tmp_path):
    """The CSV writer's layout: several stimulations on one line, OpenViBE's own codes."""
    a = SAP("maze", 0, 0, (1, 1), 3, (2, 1), "correct")
    b = SAP("maze", 0, 1, (2, 1), 1, (2, 1), "omission")
    path = tmp_path / "ov.csv"
    path.write_text(OV_SAMPLE.format(c1=pack_sap_code(a), c2=pack_sap_code(b)))
    raw = read_openvibe_csv(path, markers="packed")
    assert raw.info["sfreq"] == 8.0 and raw.ch_names == ["Fz", "Cz"]
    np.testing.assert_allclose(raw.get_data()[0, :3], [1.5e-6, 1e-6, 0.5e-6])
    desc = list(raw.annotations.description)
    assert desc[0] == "code/32769" and desc[-1] == "code/33025"  # OpenViBE stimulations kept
    got = saps_from_raw(raw)
    assert [(s.state, s.action, s.outcome) for s in got] == [
        (a.state, a.action, a.outcome),
        (b.state, b.action, b.outcome),
    ]
    assert got[0].onset == pytest.approx(0.25) and got[1].onset == pytest.approx(0.25)
    with pytest.raises(RecordingError, match="unknown or non-voltage unit"):
        read_openvibe_csv(path, markers="packed", unit="furlong")
