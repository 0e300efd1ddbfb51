"""The virtual subject: the simulated observer's EEG, its response at the marker's sample,
same seed same stream, and live over LSL (loopback) reacting to a marker stream."""

import json
import threading
import uuid

import numpy as np
import pytest

from eeg.simulate import cohort
from games.observed_agent import observation_session
from rig.errors import RigError
from rig.virtual_subject import VirtualSubject, find_subject

N = 1500  # samples (12 s at 125 Hz)


@pytest.fixture(scope="module")
def subject():
    return cohort()[0]


@pytest.fixture(scope="module")
def saps():
    saps = observation_session("maze", n_actions=200, seed=4, p_err=0.5)
    errors = [s for s in saps if s.outcome == "commission"]
    correct = [s for s in saps if s.outcome == "correct"]
    return errors, correct


def _response(subject, sap, onset_sample, seed):
    """Stream with the response minus the same stream without it (same background draws)."""
    quiet = VirtualSubject(subject, seed=seed).take(N)
    vs = VirtualSubject(subject, seed=seed)
    vs._extend(N)  # draw the background first, as the quiet stream did
    record = vs.react(sap, onset_sample)
    return vs.take(N) - quiet, record, vs


def test_the_response_starts_at_the_onset_sample_and_carries_an_errp_when_perceived(subject, saps):
    errors, correct = saps
    fz = VirtualSubject(subject).ch_names.index("Fz")
    seen_errp = seen_plain = 0
    for i, sap in enumerate(errors[:12] + correct[:12]):
        onset = 400.3
        diff, record, vs = _response(subject, sap, onset, seed=100 + i)
        assert record.sample == 401 and record.late_samples == 0
        assert np.all(diff[:, :401] == 0.0)  # nothing before the onset
        assert np.abs(diff[:, 401:540]).max() > 0.5e-6  # an evoked response after it
        assert np.all(diff[:, 401 + 140 :] == 0.0)  # and nothing after 1.1 s
        # fronto-central negativity around 250 ms only on a perceived error
        window = diff[fz, 401 + 25 : 401 + 40]
        if record.errp:
            seen_errp += 1
            assert window.min() < -1e-6
        else:
            seen_plain += 1
    assert seen_errp >= 6 and seen_plain >= 6  # errors mostly perceived, correct mostly not


def test_same_seed_same_stream_other_seed_other_stream(subject, saps):
    errors, correct = saps
    markers = [(200.0 + 40 * k, s) for k, s in enumerate(errors[:10] + correct[:10])]
    a = VirtualSubject(subject, seed=7).generate(N, markers)
    b = VirtualSubject(subject, seed=7).generate(N, markers)
    c = VirtualSubject(subject, seed=8).generate(N, markers)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (16, N) and 2e-6 < a.std() < 100e-6  # volts, EEG-sized


def test_blocks_join_without_a_seam(subject):
    vs = VirtualSubject(subject, seed=1, block=2.0, crossfade=0.5)
    x = vs.take(125 * 12)
    jumps = np.abs(np.diff(x, axis=1))
    # the steps across block joins are no larger than the steps elsewhere
    at_joins = jumps[:, [250 * k - 1 for k in range(1, 6)]].max()
    assert at_joins < 4 * np.percentile(jumps, 99)


def test_a_late_marker_gets_only_the_rest_of_its_response(subject, saps):
    errors, _ = saps
    vs = VirtualSubject(subject, seed=3)
    vs.take(500)
    record = vs.react(errors[0], 490.0)
    assert record.late_samples == 10 and record.sample == 490


def test_unknown_subject_is_a_clear_error():
    assert find_subject("S03").subject_id == "S03"
    with pytest.raises(RigError, match="unknown simulated subject 'S99'"):
        find_subject("S99")


def test_live_over_lsl_it_reacts_to_the_marker_stream(subject, saps, tmp_path):
    from eeg.markers import format_marker
    from rig.acquisition import LSLSource
    from rig.lsl import create_marker_outlet, local_clock

    tag = uuid.uuid4().hex[:8]
    eeg_name, marker_name = f"test-vs-eeg-{tag}", f"test-vs-markers-{tag}"
    markers = create_marker_outlet(marker_name)
    vs = VirtualSubject(subject, seed=5)
    stop, ready = threading.Event(), threading.Event()
    truth = tmp_path / "truth.jsonl"
    thread = threading.Thread(
        target=vs.run,
        kwargs=dict(name=eeg_name, marker_name=marker_name, stop=stop, ready=ready,
                    truth_path=truth, latency=0.2),
        daemon=True,
    )  # fmt: skip
    thread.start()
    try:
        assert ready.wait(5)
        source = LSLSource(name=eeg_name, timeout=5)
        assert source.ch_names[:3] == ["Pz", "F4", "C4"] and source.sfreq == 125.0
        assert markers.wait_for_consumers(5)
        source.start()
        errors, _ = saps
        onsets = []
        for sap in errors[:3]:
            t = local_clock()
            markers.push_sample([format_marker(sap)], t)
            onsets.append(t)
            stop.wait(0.3)
        stop.wait(0.3)
        data, stamps = source.read()
        source.stop()
    finally:
        stop.set()
        thread.join(5)
    assert data.shape[0] == 16 and data.shape[1] > 60
    assert np.all(np.abs(np.diff(stamps) - 1 / 125) < 1e-4)  # the virtual amplifier's clock
    records = [json.loads(line) for line in truth.read_text().splitlines()]
    assert [r["text"] for r in records] == [format_marker(s) for s in errors[:3]]
    # liblsl's clock synchronisation estimates the (zero) offset to tens of microseconds
    assert [r["onset"] for r in records] == pytest.approx(onsets, abs=5e-4)
    assert all(r["late_samples"] == 0 for r in records)
