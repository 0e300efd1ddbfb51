"""End to end: ``errp rig virtual-subject`` + ``errp rig observe --board LSL`` over loopback LSL,
40 actions at 0.3 s, the recording uploaded to a running platform.

The check of the onsets does not trust the rig: the virtual subject saves every sample it
published and logs each marker's timestamp, so the test finds where the rig's recording
starts in the published stream (the samples are equal) and checks that every SAP
annotation lies within one sample of its intended onset *in the virtual amplifier's own
sample count*.
"""

import json
import os
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from eeg.io import read_recording, saps_from_raw

ERRP = Path(sys.executable).parent / "errp"
N_ACTIONS, INTERVAL = 40, 0.3
pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def test_observe_a_virtual_subject_over_lsl_and_upload(daphne_server, tmp_path):
    from recordings.models import Recording
    from recordings.services import rig_create_token

    token = rig_create_token(name=f"rig-{uuid.uuid4().hex[:6]}")[1]
    tag = uuid.uuid4().hex[:8]
    eeg, markers = f"test-e2e-eeg-{tag}", f"test-e2e-markers-{tag}"
    truth, published = tmp_path / "truth.jsonl", tmp_path / "published.npz"
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    subject = subprocess.Popen(
        [str(ERRP), "rig", "virtual-subject", "--subject", "S02", "--seed", "9", "--name", eeg,
         "--markers", markers, "--truth", str(truth), "--record", str(published),
         "--latency", "0.2"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    out = tmp_path / "S02_maze_raw.fif"
    try:
        observe = subprocess.run(
            [str(ERRP), "rig", "observe", "--game", "maze", "--subject", "S02", "--seed", "1",
             "--board", "LSL", "--lsl-stream", eeg, "--lsl-timeout", "20", "--lsl-markers", markers,
             "--wait-for-consumer", "20", "--interval", str(INTERVAL), "--pause", "1",
             "--n-actions", str(N_ACTIONS), "--display", "dummy", "--no-progress", "--out", str(out),
             "--upload", daphne_server, "--token", token],
            capture_output=True, text=True, timeout=90, env=env,
        )  # fmt: skip
    finally:
        subject.send_signal(signal.SIGTERM)
        subject.wait(20)
    assert observe.returncode == 0, observe.stderr
    assert "stored as recording" in observe.stdout
    from rig.outbox import Outbox

    assert not Outbox().pending()  # went through the outbox, and left it
    assert subject.returncode == 0, subject.stderr.read()

    raw = read_recording(out)
    sfreq = raw.info["sfreq"]
    saps = saps_from_raw(raw)
    assert len(saps) == N_ACTIONS and sfreq == 125.0
    # where the recording starts in the published stream: the samples are the same numbers
    sent = np.load(published)
    stream = sent["data"].astype(float)  # µV, as published
    rec = raw.get_data() * 1e6
    starts = np.flatnonzero(np.all(np.abs(stream - rec[:, :1]) < 1e-3, axis=0))
    assert len(starts) == 1
    lag = int(starts[0])
    n = min(rec.shape[1], stream.shape[1] - lag)
    assert n >= rec.shape[1] - 1 and np.abs(rec[:, :n] - stream[:, lag : lag + n]).max() < 1e-3
    # every annotation within one sample of its intended onset, on the subject's sample count
    records = [json.loads(line) for line in truth.read_text().splitlines()]
    assert [r["text"] for r in records] == list(raw.annotations.description)
    intended = (np.array([r["onset"] for r in records]) - float(sent["t0"])) * sfreq
    annotated = np.array([s.onset for s in saps]) * sfreq + lag
    assert np.abs(annotated - intended).max() <= 1.0, annotated - intended
    assert all(r["late_samples"] == 0 for r in records)  # each response from its onset sample
    # and the platform holds it, once
    stored = Recording.objects.get()
    assert stored.n_markers == N_ACTIONS
