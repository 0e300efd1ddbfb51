"""The online decoder attached to a live session: a virtual subject over loopback LSL watches
40 actions at 0.3 s, every SAP gets its label online, and the labels equal offline decoding
of the recording the session wrote."""

import itertools
import threading
import uuid

import numpy as np
import pytest

import rig.lsl  # noqa: F401  (LSLAPICFG before pylsl)
from eeg.io import read_recording, saps_from_raw
from eeg.simulate import cohort
from games.observed_agent import iter_observation
from rig.acquisition import LSLSource
from rig.online import OnlineDecoder
from rig.replay import decode_recording
from rig.session import ObservationSession, SinkSettings
from rig.virtual_subject import VirtualSubject

pytestmark = pytest.mark.integration
N_ACTIONS, INTERVAL = 40, 0.3


def test_every_sap_of_a_live_session_is_labelled_as_offline_decoding_labels_it(model, tmp_path):
    eeg, markers = f"vs-{uuid.uuid4().hex[:8]}", f"mk-{uuid.uuid4().hex[:8]}"
    stop, ready = threading.Event(), threading.Event()
    subject = VirtualSubject(cohort(5)[1], seed=9)
    thread = threading.Thread(
        target=subject.run,
        kwargs={
            "name": eeg,
            "source_id": eeg,
            "marker_name": markers,
            "stop": stop,
            "ready": ready,
        },
        daemon=True,
    )
    thread.start()
    try:
        assert ready.wait(10)
        session = ObservationSession(
            LSLSource(source_id=eeg, timeout=10),
            tmp_path / "s02_maze_raw.fif",
            game="maze",
            sinks=SinkSettings(lsl_name=markers),
        )
        decoder = OnlineDecoder(model, session.ch_names, session.sfreq).attach(session)
        heard = []
        decoder.add_callback(heard.append)
        session.start()
        assert session.lsl_sink.wait_for_consumers(10)
        t0 = session.fixation() + 3.5  # 3 s of history before the first window
        saps = [s for s, _ in itertools.islice(iter_observation("maze", seed=8), N_ACTIONS)]
        for i, sap in enumerate(saps):
            assert session.wait_until(t0 + i * INTERVAL)
            session.show(sap)
        last = decoder.wait(N_ACTIONS - 1, timeout=10)
        path = session.close()
    finally:
        stop.set()
        thread.join(timeout=10)
    decoder.close()
    assert not decoder.dropped and heard == decoder.labels and last is decoder.labels[-1]
    assert [lab.sap for lab in decoder.labels] == saps
    recorded = read_recording(path)
    assert [s for s in saps_from_raw(recorded)] == saps
    offline = decode_recording(recorded, model)
    assert [lab.onset_sample for lab in decoder.labels] == [lab.onset_sample for lab in offline]
    assert [lab.errp for lab in decoder.labels] == [lab.errp for lab in offline]
    np.testing.assert_allclose(
        [lab.decision for lab in decoder.labels], [lab.decision for lab in offline], atol=1e-6
    )
    assert max(lab.latency for lab in decoder.labels) < 0.5
