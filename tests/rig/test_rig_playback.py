"""Replaying a recorded session through BrainFlow's PLAYBACK_FILE board gives the labels that
offline decoding of the file gives.

The recording is a simulated observer's Maze session written by BrainFlow's own
``DataFilter.write_file`` (Cyton+Daisy layout, with its marker row and side-car code table).
BrainFlow's playback board streams it again in real time (it does not replay the marker
row: BrainFlow 5.24 zeroes it), so the replay takes each SAP from the recording's markers, at its
sample, when the replayed stream reaches it -- as a display would show it.
"""

import time

import numpy as np
import pytest

from eeg.io import read_brainflow_csv, write_brainflow_csv
from eeg.simulate import cohort, simulate_session
from rig.online import OnlineDecoder
from rig.replay import decode_recording

pytestmark = pytest.mark.integration


def test_playback_replay_gives_the_offline_labels(model, tmp_path):
    from rig.acquisition import BrainFlowSource

    session = simulate_session(cohort(5)[1], "maze", 18, seed=5, interval=0.5, pause=3.52)
    csv, _ = write_brainflow_csv(tmp_path / "S02_maze.csv", session, board="CYTON_DAISY_BOARD")
    recorded = read_brainflow_csv(csv, board="CYTON_DAISY_BOARD")
    offline = decode_recording(recorded, model)
    assert len(offline) == 18

    sfreq = recorded.info["sfreq"]
    markers = [(int(round(lab.sap.onset * sfreq)), lab.sap) for lab in offline]
    source = BrainFlowSource("PLAYBACK_FILE", file=csv, master_board="CYTON_DAISY")
    decoder = OnlineDecoder(model, source.ch_names, source.sfreq)
    received = []
    source.start()
    try:
        deadline = time.monotonic() + recorded.times[-1] + 15
        while len(decoder.labels) < len(offline) and time.monotonic() < deadline:
            data, stamps = source.read()
            if stamps.size:
                received.append(data)
                decoder.push_chunk(data, stamps)
            while markers and markers[0][0] < decoder.n_samples:
                sample, sap = markers.pop(0)
                decoder.push_marker(sap, sample=sample)
            time.sleep(0.02)
    finally:
        source.stop()
    decoder.close()
    assert not decoder.dropped and not markers
    replayed = np.concatenate(received, axis=1)
    # the replay is the recording, sample for sample, from its first sample on
    np.testing.assert_allclose(
        replayed[:, : recorded.n_times], recorded.get_data()[:, : replayed.shape[1]], atol=1e-12
    )
    assert [lab.errp for lab in decoder.labels] == [lab.errp for lab in offline]
    assert [lab.onset_sample for lab in decoder.labels] == [lab.onset_sample for lab in offline]
    np.testing.assert_allclose(
        [lab.decision for lab in decoder.labels], [lab.decision for lab in offline], rtol=1e-9
    )
    assert 0 < sum(lab.errp for lab in offline) < len(offline)  # not a constant labeller
