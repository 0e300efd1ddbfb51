"""Continuous recording: the sample clock, and a session killed mid-way leaves a readable file
that lacks at most the last second or two."""

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from eeg.io import read_recording, saps_from_raw
from games.sap import SAP
from rig.errors import RigError
from rig.recorder import SampleClock, SessionRecorder, continuous_paths, local_position

ERRP = Path(sys.executable).parent / "errp"


def test_the_sample_clock_removes_arrival_jitter():
    rng = np.random.default_rng(0)
    n, fs, t0 = 5000, 125.0, 1000.0
    true = t0 + np.arange(n) / (fs * 1.0002)  # the amplifier's crystal is 200 ppm fast
    # samples arrive in bursts of 8, stamped at arrival (up to 60 ms late), as over a dongle
    arrival = np.repeat(true[7::8], 8) + rng.uniform(0, 0.01, n)
    clock = SampleClock(fs)
    for k in range(0, n, 37):  # fed in uneven chunks
        clock.update(arrival[k : k + 37])
    assert 1 / clock.period == pytest.approx(fs * 1.0002, rel=2e-5)
    lag = np.mean(arrival - true)
    assert clock.origin == pytest.approx(t0 + lag, abs=2e-3)
    assert clock.position(true[2500] + lag) == pytest.approx(2500, abs=0.3)


def test_markers_are_placed_on_the_clock_fitted_around_them():
    rng = np.random.default_rng(1)
    # a source whose rate changes (a loaded machine's synthetic board): 250 Hz, then 240 Hz
    true = np.concatenate([np.arange(2500) / 250.0, 10.0 + np.arange(1, 2401) / 240.0]) + 500
    arrival = true + rng.uniform(0, 0.004, true.size)  # stamped on arrival
    for k in (300, 2000, 3100, 4800):  # 2 s or more from the change
        assert local_position(arrival, true[k] + 0.002) == pytest.approx(k, abs=0.5)
    # a single global line would misplace the markers by several samples
    clock = SampleClock(250.0)
    clock.update(arrival)
    assert abs(clock.position(true[300] + 0.002) - 300) > 3


def test_a_recorder_refuses_outputs_it_would_clobber(tmp_path):
    out = tmp_path / "s_raw.fif"
    csv, table = continuous_paths(out)
    assert (csv.name, table.name) == ("s.openvibe.csv", "s.openvibe.markers.json")
    csv.write_text("old")
    with pytest.raises(RigError, match="exists"):
        SessionRecorder(out, ["Cz"], 125.0)
    with pytest.raises(RigError, match="does not exist"):
        SessionRecorder(tmp_path / "nope" / "s.fif", ["Cz"], 125.0)


def test_markers_that_arrive_after_their_samples_were_written_are_kept(tmp_path):
    rec = SessionRecorder(tmp_path / "s.fif", ["Cz", "Pz"], 100.0, safety=0.0)
    rec.open()
    t = 50.0 + np.arange(400) / 100.0
    rec.add_chunk(np.full((2, 400), 1e-6), t)
    rec.flush(now=t[-1] + 1)  # everything written
    sap = SAP("maze", 0, 0, (1, 1), 1, (1, 2), "correct")
    rec.add_marker(sap, "sap/v1 game=maze ep=0 step=0 s=1:1 a=1 s2=1:2 o=correct", t[123])
    rec.flush(now=t[-1] + 2)
    rec.abort()
    saps = saps_from_raw(read_recording(rec.csv_path))
    assert len(saps) == 1 and saps[0].onset == pytest.approx(1.23, abs=1e-6)


def test_a_killed_session_leaves_a_readable_file_missing_only_the_last_seconds(tmp_path):
    import pylsl

    import rig.lsl  # noqa: F401

    out = tmp_path / "killed.fif"
    markers = f"test-kill-markers-{uuid.uuid4().hex[:8]}"
    interval = 0.2
    proc = subprocess.Popen(
        [str(ERRP), "rig", "observe", "--game", "catch", "--subject", "S01", "--out", str(out),
         "--board", "SYNTHETIC", "--display", "none", "--interval", str(interval),
         "--pause", "0.5", "--n-actions", "500", "--lsl-markers", markers, "--no-progress",
         "--wait-for-consumer", "20"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        inlet = pylsl.StreamInlet(rig.lsl.resolve_stream(name=markers, timeout=20))
        inlet.open_stream(timeout=10)
        received = []
        deadline = time.monotonic() + 30
        while len(received) < 25 and time.monotonic() < deadline:
            texts, _ = inlet.pull_chunk(timeout=0.1)
            received += [t[0] for t in texts]
        assert len(received) >= 25, proc.stderr.read() if proc.poll() is not None else ""
        os.kill(proc.pid, signal.SIGKILL)  # no clean-up of any kind
        proc.wait(10)
        received += [t[0] for t in inlet.pull_chunk(timeout=0.0)[0]]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    csv, table = continuous_paths(out)
    assert not out.exists()  # the final file is never written half
    raw = read_recording(csv)  # the platform's reader, side-car table included
    texts = [s for s in raw.annotations.description]
    assert texts == received[: len(texts)]  # every marker on disk, in order, none invented
    lost = len(received) - len(texts)
    # 1 s between flushes + 0.25 s safety; 2 s allows for a starved thread on a loaded machine
    assert lost <= int(2.0 / interval) + 1, f"{lost} of {len(received)} markers lost"
    saps = saps_from_raw(raw)
    # the data on disk reaches the last marker on disk: it falls within the last sample's
    # period (a marker's onset lies between two samples)
    assert raw.times[-1] + 1.0 / raw.info["sfreq"] >= saps[-1].onset
    assert json.loads(table.read_text())["format"] == "errp-marker-table/v1"
