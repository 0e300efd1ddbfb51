"""The online decoder: labels as soon as the window is in, the same as offline, checked models."""

import os
import tempfile
import time
import uuid

import numpy as np
import pytest

from eeg.models import ModelError, ModelMismatch, load_model, save_model
from eeg.simulate import cohort, simulate_session
from games.sap import SAP
from rig.label_text import format_label, parse_label
from rig.model_source import OnlineError, load_online_model
from rig.online import OnlineDecoder
from rig.replay import decode_recording


def _lsl():
    try:
        import rig.lsl  # noqa: F401
    except ImportError:  # before the rig's LSL module lands: the same loopback config
        cfg = os.path.join(tempfile.mkdtemp(), "lsl_api.cfg")
        with open(cfg, "w") as f:
            f.write(
                "[ports]\nIPv6 = disable\n[multicast]\nResolveScope = machine\n"
                "[lab]\nKnownPeers = {127.0.0.1}\n"
            )
        os.environ["LSLAPICFG"] = cfg
    import pylsl

    return pylsl


@pytest.fixture(scope="module")
def session():
    """A Maze session of the same subject, 1 action a second (unseen by the model)."""
    return simulate_session(
        cohort(5)[1], "maze", 90, seed=7, interval=1.0, pause=2.0, return_truth=True
    )


def _stream(raw, decoder, rng, *, t0=1000.0, markers_late=False):
    """Push ``raw`` in chunks of 1-12 samples as an amplifier would; markers at their onset."""
    from eeg.io.base import saps_from_raw

    sf = raw.info["sfreq"]
    data = raw.get_data()
    saps = saps_from_raw(raw)
    n, k, m = data.shape[1], 0, 0
    tickets = []
    while k < n:
        size = int(rng.integers(1, 13))
        ts = t0 + np.arange(k, min(n, k + size)) / sf
        while not markers_late and m < len(saps) and t0 + saps[m].onset <= ts[-1]:
            tickets.append(decoder.push_marker(saps[m], t0 + saps[m].onset))
            m += 1
        decoder.push_chunk(data[:, k : k + size], ts)
        # late markers: each SAP's marker arrives 0.5 s after the frame was shown
        while markers_late and m < len(saps) and t0 + saps[m].onset + 0.5 <= ts[-1]:
            tickets.append(decoder.push_marker(saps[m], t0 + saps[m].onset))
            m += 1
        k += size
    return tickets


@pytest.mark.parametrize("markers_late", [False, True])
def test_streamed_labels_equal_offline_decoding_of_the_recording(model, session, markers_late):
    raw, truth = session
    decoder = OnlineDecoder(model, raw.ch_names, raw.info["sfreq"], clock=time.monotonic)
    seen = []
    decoder.add_callback(seen.append)
    tickets = _stream(raw, decoder, np.random.default_rng(3), markers_late=markers_late)
    decoder.close()
    offline = decode_recording(raw, model)
    assert len(offline) == 90 and not decoder.dropped
    assert [lab.ticket for lab in decoder.labels] == tickets == list(range(90))
    assert seen == decoder.labels
    assert [lab.errp for lab in decoder.labels] == [lab.errp for lab in offline]
    np.testing.assert_allclose(
        [lab.decision for lab in decoder.labels], [lab.decision for lab in offline], rtol=1e-9
    )
    assert [lab.onset_sample for lab in decoder.labels] == [lab.onset_sample for lab in offline]
    # the labels carry information about the errors the simulated observer perceived
    errp = np.array([lab.errp for lab in offline])
    perceived = truth["errp"]
    bacc = (errp[perceived].mean() + (1 - errp[~perceived]).mean()) / 2
    assert bacc > 0.7, bacc


def test_a_label_is_published_when_the_last_sample_of_its_window_arrives(model, session):
    raw, _ = session
    sf = raw.info["sfreq"]
    data = raw.get_data()
    decoder = OnlineDecoder(model, raw.ch_names, sf, clock=time.monotonic)
    sap = SAP("maze", 0, 0, (1, 1), 1, (1, 2), "correct")
    onset = 700  # sample of the onset
    decoder.push_chunk(data[:, :onset], np.arange(onset) / sf)
    ticket = decoder.push_marker(sap, onset / sf)
    last = onset + int(round(0.8 * sf))  # the epoch's last sample
    assert decoder.push_chunk(data[:, onset:last], np.arange(onset, last) / sf) == []
    assert decoder.n_pending == 1
    labels = decoder.push_chunk(data[:, last : last + 1], np.array([last / sf]))
    assert len(labels) == 1 and labels[0].ticket == ticket and labels[0].onset_sample == onset
    assert labels[0].window_end == pytest.approx(last / sf)
    assert decoder.wait(ticket, timeout=0.1) is labels[0]


def test_markers_outside_the_data_are_reported_not_lost(model, session):
    raw, _ = session
    sf = raw.info["sfreq"]
    data = raw.get_data()
    decoder = OnlineDecoder(model, raw.ch_names, sf, buffer_s=10, clock=time.monotonic)
    sap = SAP("maze", 0, 0, (1, 1), 1, (1, 2), "correct")
    early = decoder.push_marker(sap, 99.0)  # before the first sample (t = 100 s)
    decoder.push_chunk(data[:, :2500], 100.0 + np.arange(2500) / sf)  # 20 s
    with pytest.raises(RuntimeError, match="before the stream's first sample"):
        decoder.wait(early, timeout=0.1)
    old = decoder.push_marker(sap, 101.0)  # its window left the 10-s buffer
    with pytest.raises(RuntimeError, match="no longer buffered"):
        decoder.wait(old, timeout=0.1)
    never = decoder.push_marker(sap, 119.9)
    with pytest.raises(TimeoutError, match="no label"):
        decoder.wait(never, timeout=0.05)
    decoder.close()
    with pytest.raises(RuntimeError, match="stream ended"):
        decoder.wait(never, timeout=0.1)
    assert len(decoder.dropped) == 3 and not decoder.labels


def test_a_model_that_does_not_fit_the_stream_is_refused_before_the_session(
    model, model_path, tmp_path
):
    names = list(model.metadata_["ch_names"])
    with pytest.raises(ModelMismatch, match=r"trained at 125 Hz, the stream is at 250 Hz"):
        OnlineDecoder(model, names, 250.0)
    with pytest.raises(ModelMismatch, match=r"channels the stream lacks: Cz"):
        OnlineDecoder(model, [c for c in names if c != "Cz"] + ["X1"], 125.0)
    # extra stream channels are fine: the model's are picked by name, in its order
    decoder = OnlineDecoder(model, ["AUX"] + names[::-1], 125.0)
    assert [(["AUX"] + names[::-1])[i] for i in decoder.picks] == names
    # a model file without channel names / rate cannot be checked: refused
    bare = tmp_path / "bare.errp.npz"
    save_model(bare, load_model(model_path))
    with pytest.raises(ModelMismatch, match="does not record its channel names"):
        OnlineDecoder(load_online_model(bare), names, 125.0)
    with pytest.raises(ModelError, match="no such file"):
        load_online_model(tmp_path / "missing.errp.npz")


def test_labels_go_out_on_an_lsl_stream_stamped_at_the_saps_onset(model, session):
    pylsl = _lsl()
    raw, _ = session
    name = f"ErrPLabels-{uuid.uuid4().hex[:8]}"
    decoder = OnlineDecoder(model, raw.ch_names, raw.info["sfreq"], lsl_outlet=name, source_id=name)
    streams = pylsl.resolve_byprop("name", name, timeout=5.0)
    assert streams, "label stream not found on loopback"
    inlet = pylsl.StreamInlet(streams[0])
    inlet.open_stream(timeout=5.0)
    time.sleep(0.2)
    sub = raw.copy().crop(0, 20)
    _stream(sub, decoder, np.random.default_rng(1), t0=50.0)
    got = []
    deadline = time.monotonic() + 5
    while len(got) < len(decoder.labels) and time.monotonic() < deadline:
        sample, ts = inlet.pull_sample(timeout=0.5)
        if sample:
            got.append((sample[0], ts))
    assert len(decoder.labels) >= 15 and len(got) == len(decoder.labels)
    for (text, ts), label in zip(got, decoder.labels, strict=True):
        assert text == format_label(label)
        sap, errp, p = parse_label(text)
        assert (
            sap == label.sap
            and errp == label.errp
            and p == pytest.approx(label.probability, abs=1e-4)
        )
        assert ts == pytest.approx(label.onset, abs=1e-6) == 50.0 + label.sap.onset


def test_a_model_is_downloaded_by_url_with_the_rig_token_once(model_path, tmp_path):
    import http.server
    import threading

    hits = []

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 - http.server's name
            hits.append(self.path)
            if self.headers.get("Authorization") != "Token rig-secret":
                self.send_response(302)
                self.send_header("Location", "/accounts/login/?next=" + self.path)
                self.end_headers()
                return
            body = model_path.read_bytes()
            self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_port}/jobs/7/files/decoder-S02-catch.errp.npz"
    try:
        with pytest.raises(OnlineError, match=r"302 Found \(redirect to /accounts/login"):
            load_online_model(url, token="wrong", cache_dir=tmp_path)
        assert list(tmp_path.iterdir()) == []  # nothing half-written
        model = load_online_model(url, token="rig-secret", cache_dir=tmp_path)
        again = load_online_model(url, token="rig-secret", cache_dir=tmp_path)
    finally:
        server.shutdown()
        server.server_close()
    assert len(hits) == 2  # the second load came from the cache
    assert model.metadata_["ch_names"] == again.metadata_["ch_names"]
    assert model.metadata_["source"] == url
    (cached,) = tmp_path.iterdir()
    assert cached.read_bytes() == model_path.read_bytes()
    with pytest.raises(OnlineError, match="cannot download"):
        load_online_model(url.replace("/jobs/7/", "/jobs/8/"), token="x", cache_dir=tmp_path)


def test_onsets_follow_the_fitted_sample_clock_not_the_jittery_arrival_stamps(model, session):
    """BrainFlow stamps samples when they are read: bursts, a few ms late, irregularly. The
    decoder places a marker on the least-squares sample clock, as the recorder places the
    file's annotations, so jitter moves no onset."""
    from rig.recorder import SampleClock

    raw, _ = session
    sf = raw.info["sfreq"]
    data = raw.get_data()
    rng = np.random.default_rng(12)
    n, k, stamps, chunks = data.shape[1], 0, [], []
    while k < n:
        size = int(rng.integers(1, 9))  # up to 64 ms of samples per read
        arrival = 500.0 + (k + size - 1) / sf + rng.uniform(0.0, 0.010)  # read a bit late
        stamps.append(arrival - (size - 1 - np.arange(size)) * 0.0002)  # stamped in a burst
        chunks.append((k, size))
        k += size
    stamps = np.concatenate(stamps)[:n]
    final = SampleClock(sf)
    final.update(stamps)
    from eeg.io.base import saps_from_raw

    saps = saps_from_raw(raw)
    onsets = [500.0 + s.onset for s in saps]  # the display's flip times, true clock
    expected = [int(round(final.position(t))) for t in onsets]
    got = {}
    for mode in ("fit", "nearest"):
        decoder = OnlineDecoder(model, raw.ch_names, sf, clock=time.monotonic, onset_clock=mode)
        m = 0
        for k, size in chunks:
            ts = stamps[k : k + size]
            while m < len(saps) and onsets[m] <= ts[-1] - 0.05:
                decoder.push_marker(saps[m], onsets[m])
                m += 1
            decoder.push_chunk(data[:, k : k + size], ts)
        got[mode] = [lab.onset_sample for lab in decoder.labels]
    assert got["fit"] == expected  # the samples the recorder writes for these markers
    assert got["nearest"] != expected  # nearest-stamp placement is moved by the jitter
    with pytest.raises(ValueError, match="onset_clock"):
        OnlineDecoder(model, raw.ch_names, sf, onset_clock="linear")


def test_an_epoch_with_missing_samples_is_reported_and_the_next_one_decoded(model, session):
    raw, _ = session
    sf = raw.info["sfreq"]
    data = raw.get_data().copy()
    data[3, 900:905] = np.nan  # an amplifier drop-out inside the first window
    decoder = OnlineDecoder(model, raw.ch_names, sf, clock=time.monotonic)
    sap = SAP("maze", 0, 0, (1, 1), 1, (1, 2), "correct")
    bad, good = decoder.push_marker(sap, 880 / sf), decoder.push_marker(sap, 2000 / sf)
    decoder.push_chunk(data[:, :2200], np.arange(2200) / sf)
    with pytest.raises(RuntimeError, match="decoding failed .*NaN"):
        decoder.wait(bad, timeout=0.1)
    assert decoder.wait(good, timeout=0.1).onset_sample == 2000
