"""EEG sources: clear errors before anything starts, volts and local-clock timestamps."""

import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

import rig.lsl
from rig.acquisition import BrainFlowSource, LSLSource, check_serial_port
from rig.errors import RigError
from rig.lsl import create_eeg_outlet, local_clock

ERRP = Path(sys.executable).parent / "errp"


def test_lsl_stays_on_this_machine():
    assert os.environ["LSLAPICFG"] == str(rig.lsl.LOOPBACK_CONFIG)
    text = rig.lsl.LOOPBACK_CONFIG.read_text()
    assert "ResolveScope = machine" in text and "KnownPeers = {127.0.0.1}" in text


def test_a_missing_serial_port_is_named():
    with pytest.raises(RigError, match=r"serial port /dev/ttyUSB-errp-missing does not exist"):
        BrainFlowSource("CYTON", serial_port="/dev/ttyUSB-errp-missing")
    with pytest.raises(RigError, match="board CYTON_DAISY needs a serial port"):
        BrainFlowSource("CYTON_DAISY")
    with pytest.raises(RigError, match="is not a serial device"):
        check_serial_port(__file__)


def test_a_busy_serial_port_names_the_process_holding_it():
    controller, device = os.openpty()
    port = os.ttyname(device)
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"import time; f = open({port!r}, 'rb', buffering=0); time.sleep(30)",
        ]
    )
    try:
        deadline = time.monotonic() + 10
        while True:
            try:
                check_serial_port(port)
            except RigError as error:
                message = str(error)
                break
            assert time.monotonic() < deadline, "the holder never showed up"
            time.sleep(0.05)
    finally:
        holder.kill()
        holder.wait()
        os.close(controller)
        os.close(device)
    assert f"serial port {port} is busy" in message and f"pid {holder.pid}" in message


def test_an_absent_lsl_stream_is_a_clear_error_quickly():
    name = f"test-absent-{uuid.uuid4().hex[:8]}"
    start = time.monotonic()
    with pytest.raises(RigError, match=f"no LSL stream with name='{name}' found on this machine"):
        LSLSource(name=name, timeout=0.5)
    assert time.monotonic() - start < 3


def test_an_lsl_stream_without_channel_labels_is_refused():
    import pylsl

    name = f"test-nolabels-{uuid.uuid4().hex[:8]}"
    info = pylsl.StreamInfo(name, "EEG", 4, 250.0, pylsl.cf_float32, uuid.uuid4().hex)
    outlet = pylsl.StreamOutlet(info)
    with pytest.raises(RigError, match="does not name its 4 channels"):
        LSLSource(name=name, timeout=3)
    del outlet


def test_an_lsl_source_gives_volts_on_the_local_clock():
    name = f"test-eeg-{uuid.uuid4().hex[:8]}"
    outlet = create_eeg_outlet(name, ["Cz", "Pz"], 100.0, unit="microvolts")
    source = LSLSource(name=name, timeout=5)
    assert source.ch_names == ["Cz", "Pz"] and source.sfreq == 100.0
    source.start()
    assert outlet.wait_for_consumers(5)
    t0 = local_clock()
    values = np.arange(40, dtype=np.float32).reshape(20, 2)  # µV
    outlet.push_chunk(values, t0)  # liblsl back-dates the earlier samples at the nominal rate
    data, stamps = np.zeros((2, 0)), np.zeros(0)
    deadline = time.monotonic() + 5
    while stamps.size < 20 and time.monotonic() < deadline:
        d, s = source.read()
        data, stamps = np.concatenate([data, d], axis=1), np.concatenate([stamps, s])
        time.sleep(0.02)
    source.stop()
    assert data.shape == (2, 20)
    assert np.allclose(data, values.T * 1e-6)
    assert stamps[-1] == pytest.approx(t0, abs=5e-4)
    assert np.allclose(np.diff(stamps), 0.01, atol=1e-6)


def test_the_synthetic_board_streams_volts_on_the_local_clock():
    source = BrainFlowSource("SYNTHETIC")
    assert len(source.ch_names) == 16 and source.sfreq == 250.0
    source.start()
    try:
        time.sleep(0.5)
        data, stamps = source.read()
        now = local_clock()
    finally:
        source.stop()
    assert data.shape[0] == 16 and 60 < data.shape[1] < 200
    assert np.abs(data).max() < 5e-3  # volts, not µV
    assert now - 0.6 < stamps[0] < stamps[-1] <= now + 0.01


def _observe(*args, timeout=60):
    return subprocess.run(
        [str(ERRP), "rig", "observe", "--game", "maze", "--subject", "S01", *args],
        capture_output=True, text=True, timeout=timeout,
        env={**os.environ, "SDL_VIDEODRIVER": "dummy"},
    )  # fmt: skip


def test_observe_refuses_before_the_session_starts(tmp_path):
    out = tmp_path / "s.fif"
    missing = _observe("--board", "CYTON", "--serial-port", "/dev/ttyUSB-errp-x", "--out", str(out))
    assert (
        missing.returncode == 2
        and "serial port /dev/ttyUSB-errp-x does not exist" in missing.stderr
    )
    absent = _observe(
        "--board", "LSL", "--lsl-stream", f"absent-{uuid.uuid4().hex[:6]}", "--lsl-timeout", "0.5",
        "--out", str(out),
    )  # fmt: skip
    assert absent.returncode == 2 and "no LSL stream with name=" in absent.stderr
    out.write_bytes(b"x")
    exists = _observe("--display", "none", "--out", str(out))
    assert exists.returncode == 2 and f"{out} exists" in exists.stderr
    wrong = _observe("--display", "none", "--out", str(tmp_path / "s.txt"))
    assert wrong.returncode == 2 and "must end in .fif, .edf or .vhdr" in wrong.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.fif"]  # nothing written


def test_playback_file_replays_a_brainflow_recording_sample_for_sample(tmp_path):
    from eeg.io import write_brainflow_csv
    from eeg.simulate import cohort, simulate_session

    raw = simulate_session(cohort()[2], "maze", 2, seed=1, pause=0.3, interval=0.5)
    path, _ = write_brainflow_csv(tmp_path / "session.csv", raw, board="CYTON_DAISY_BOARD")
    source = BrainFlowSource("PLAYBACK_FILE", file=path, master_board="CYTON_DAISY")
    assert source.ch_names == raw.ch_names and source.sfreq == 125.0
    source.start()
    data, stamps = np.zeros((16, 0)), np.zeros(0)
    deadline = time.monotonic() + 10
    try:
        while not source.finished and time.monotonic() < deadline:
            d, s = source.read()
            data, stamps = np.concatenate([data, d], axis=1), np.concatenate([stamps, s])
            time.sleep(0.05)
    finally:
        source.stop()
    assert data.shape[1] >= raw.n_times and source.finished  # the whole file, then the end
    # µV with 6 decimals in the CSV
    assert np.abs(data[:, : raw.n_times] - raw.get_data()).max() < 1e-11
    assert np.median(np.diff(stamps)) == pytest.approx(1 / 125, rel=0.05)  # replayed in real time
    with pytest.raises(RigError, match="playback file .* does not exist"):
        BrainFlowSource("PLAYBACK_FILE", file=tmp_path / "nope.csv")
