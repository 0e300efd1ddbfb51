"""A live session on BrainFlow's synthetic board: every marker reaches every sink, the
listeners see what is recorded, and the final file carries one annotation per SAP."""

import itertools
import time
import uuid

import numpy as np
import pytest

import rig.lsl  # noqa: F401  (LSLAPICFG before pylsl)
from eeg.io import read_brainflow_csv, read_recording, saps_from_raw
from eeg.markers import MarkerTable, format_marker
from games.observed_agent import iter_observation
from rig.acquisition import BrainFlowSource
from rig.display import PygameDisplay
from rig.errors import RigError
from rig.lsl import local_clock
from rig.openvibe_tcp import TCPTaggingServer
from rig.recorder import local_position
from rig.session import ObservationSession, SinkSettings

N_ACTIONS = 12
INTERVAL = 0.25


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    import pylsl

    folder = tmp_path_factory.mktemp("session")
    marker_name = f"test-session-markers-{uuid.uuid4().hex[:8]}"
    server = TCPTaggingServer(port=0).start()
    source = BrainFlowSource("SYNTHETIC", stream_to=folder / "board.csv")
    session = ObservationSession(
        source,
        folder / "s01_maze_raw.fif",
        game="maze",
        display=PygameDisplay(fullscreen=False, size=(640, 480), driver="dummy"),
        sinks=SinkSettings(lsl_name=marker_name, openvibe=f"127.0.0.1:{server.port}"),
    )
    session.recorder.table_paths.append(folder / "board.markers.json")  # beside BrainFlow's file
    chunks, heard = [], []
    session.add_chunk_listener(lambda data, ts: chunks.append((data.copy(), ts.copy())))
    session.add_marker_listener(lambda sap, text, onset: heard.append((sap, text, onset)))
    inlet = pylsl.StreamInlet(rig.lsl.resolve_stream(name=marker_name, timeout=5))
    inlet.open_stream(timeout=5)
    session.start()
    t0 = session.fixation("test") + 0.5
    saps = [s for s, _ in itertools.islice(iter_observation("maze", seed=2), N_ACTIONS)]
    onsets = []
    for i, sap in enumerate(saps):
        assert session.wait_until(t0 + i * INTERVAL)
        onsets.append(session.show(sap))
    lsl_texts, lsl_stamps = [], []
    while len(lsl_texts) < N_ACTIONS and local_clock() < onsets[-1] + 5:
        texts, stamps = inlet.pull_chunk(timeout=0.2)
        lsl_texts += texts
        lsl_stamps += stamps
    inlet.close_stream()
    path = session.close()
    tags = server.wait_for(N_ACTIONS, timeout=5)
    server.stop()
    return dict(
        folder=folder, path=path, session=session, saps=saps, onsets=np.array(onsets),
        chunks=chunks, heard=heard, lsl=(lsl_texts, lsl_stamps), tags=tags,
    )  # fmt: skip


def test_the_final_file_has_one_annotation_per_sap_at_its_onset(recorded):
    raw = read_recording(recorded["path"])
    saps = saps_from_raw(raw)
    assert [format_marker(s) for s in saps] == [format_marker(s) for s in recorded["saps"]]
    _, stamps = recorded["session"].recorder.data()
    expected = [local_position(stamps, t) / raw.info["sfreq"] for t in recorded["onsets"]]
    assert np.abs(np.array([s.onset for s in saps]) - expected).max() < 1e-6
    # the spacing of the annotations is the spacing of the flips (late flips included)
    spacing = np.diff([s.onset for s in saps]) - np.diff(recorded["onsets"])
    assert np.abs(spacing).max() < 1 / raw.info["sfreq"]
    assert raw.info["sfreq"] == 250.0 and raw.ch_names[0] == "Fz"


def test_the_continuous_file_holds_the_same_recording(recorded):
    final = read_recording(recorded["path"])
    csv = read_recording(recorded["session"].recorder.csv_path)
    assert csv.n_times == final.n_times
    assert np.abs(csv.get_data() - final.get_data()).max() < 1e-10  # 0.1 nV: 4 decimals of µV
    a, b = saps_from_raw(final), saps_from_raw(csv)
    assert [s.to_dict() | {"onset": 0} for s in a] == [s.to_dict() | {"onset": 0} for s in b]
    assert np.abs(np.array([s.onset for s in a]) - [s.onset for s in b]).max() < 1 / 250


def test_listeners_see_every_sample_and_every_marker(recorded):
    data = np.concatenate([c[0] for c in recorded["chunks"]], axis=1)
    stamps = np.concatenate([c[1] for c in recorded["chunks"]])
    recorded_data, recorded_stamps = recorded["session"].recorder.data()
    assert np.array_equal(data, recorded_data) and np.array_equal(stamps, recorded_stamps)
    assert [h[2] for h in recorded["heard"]] == list(recorded["onsets"])
    assert [h[1] for h in recorded["heard"]] == [format_marker(s) for s in recorded["saps"]]


def test_the_lsl_outlet_carries_each_text_at_its_onset(recorded):
    texts, stamps = recorded["lsl"]
    assert [t[0] for t in texts] == [format_marker(s) for s in recorded["saps"]]
    assert np.abs(np.array(stamps) - recorded["onsets"]).max() < 1e-9


def test_openvibe_gets_each_code_within_milliseconds_of_the_flip(recorded):
    table = recorded["session"].codebook.table()
    tags = recorded["tags"]
    assert [table.text_for(t.code) for t in tags] == [format_marker(s) for s in recorded["saps"]]
    delay = np.array([t.arrival for t in tags]) - recorded["onsets"]
    assert np.all(delay > 0) and np.median(delay) < 0.005 and delay.max() < 0.2


def test_brainflow_marker_row_carries_the_codes_near_the_onsets(recorded):
    folder = recorded["folder"]
    board = read_brainflow_csv(folder / "board.csv", board="SYNTHETIC_BOARD")
    table = MarkerTable.read(folder / "board.markers.json")
    assert len(table) == N_ACTIONS
    saps = saps_from_raw(board)
    assert [format_marker(s) for s in saps] == [format_marker(s) for s in recorded["saps"]]
    final = saps_from_raw(read_recording(recorded["path"]))
    # BrainFlow puts the code on the next sample the board delivers after insert_marker;
    # the synthetic board delivers in bursts, so that sample can be a few ms later
    lag = np.array([b.onset for b in saps]) - [f.onset for f in final]
    assert np.all(np.abs(lag) < 0.05), lag


def test_stamping_follows_the_flip_within_a_few_milliseconds(recorded):
    offsets = recorded["session"].stamp_offsets()
    assert len(offsets) == N_ACTIONS and np.all(offsets >= 0) and np.median(offsets) < 0.005


def test_a_closed_session_refuses_to_show(recorded):
    with pytest.raises(RigError, match="closed"):
        recorded["session"].show(recorded["saps"][0])


def test_an_amplifier_that_goes_silent_stops_the_session_with_a_clear_error(tmp_path):
    from rig.acquisition import LSLSource
    from rig.lsl import create_eeg_outlet

    name = f"test-silent-{uuid.uuid4().hex[:8]}"
    outlet = create_eeg_outlet(name, ["Cz", "Pz"], 100.0)
    session = ObservationSession(
        LSLSource(name=name, timeout=5), tmp_path / "silent.fif", game="maze",
        sinks=SinkSettings(lsl_name=None), stall_timeout=0.5,
    )  # fmt: skip
    session.start()
    assert outlet.wait_for_consumers(5)
    outlet.push_chunk(np.zeros((50, 2), np.float32), local_clock())
    sap = next(iter_observation("maze", seed=0))[0]
    deadline = local_clock() + 10
    while session.error is None and local_clock() < deadline:
        time.sleep(0.05)  # nothing more arrives
    with pytest.raises(RigError, match=r"no EEG from LSL stream .* for 0.5 s"):
        session.show(sap)
    with pytest.raises(RigError, match="what was recorded is in .*silent.openvibe.csv"):
        session.close()
    assert read_recording(session.recorder.csv_path).n_times == 50
