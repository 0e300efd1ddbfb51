"""Benchmark of the rig's online ErrP decoder: label latency after the window closes.

Run ``python benchmarks/bench_rig_latency.py`` (about 2.5 minutes of real-time streaming) or
``--quick`` (about 30 s); writes ``benchmarks/results/rig_latency.json`` and prints a table.

The set-up is a rig's, on loopback LSL (``rig.lsl``):

- an *amplifier process* publishes a simulated Cyton+Daisy session (16 ch, 125 Hz, subject
  S02, Maze) on an LSL EEG outlet in real time, in chunks of ``--chunk`` samples (BrainFlow
  and OpenBCI's LSL app push a few samples at a time), each sample stamped with the
  :func:`pylsl.local_clock` time it is "acquired";
- the *rig process* (this one) reads the inlet (``pull_sample`` with a timeout, then
  ``pull_chunk`` of what else is there), feeds :class:`rig.online.OnlineDecoder`, and a
  display thread pushes each SAP marker at its onset, as the display would;
- the decoder publishes each label on an LSL label outlet; a consumer thread reads it (what
  the RL loop or LabRecorder sees).

Figures (seconds, reported in ms):

- ``label_latency``: label published - timestamp of the epoch's last sample (onset + 0.8 s):
  goal p99 < 50 ms. It includes the amplifier's chunking, LSL transport, the read loop and
  the decode.
- ``consumer_latency``: the label received by another LSL inlet - the same timestamp.
- ``decode``: filtering + epoching + decoding of one SAP inside the decoder, wall clock:
  goal p99 < 5 ms; ``decode_cpu``: the same as CPU time of the decoding thread (the work
  itself: on a shared, loaded machine the wall-clock tail is time spent waiting for a core).
- references, same run: ``arrival_delay`` (the epoch's last sample received - its
  timestamp: the part of the latency that is transport, not decoding), ``offline_batched``
  (the same SAPs decoded from the recording in one batch, per epoch) and ``offline_per_sap``
  (:func:`rig.replay.decode_recording`, the same path one SAP at a time, no streaming).
- ``cpu``: CPU time of the rig process over the streaming, as a share of one core.
- ``filters``: why the online path band-passes a window (:func:`compare_filters`): AUC and
  agreement with offline labels of the window, of a causal filter along the stream, and of
  the offline zero-phase reference, on an unseen 400-action session.
- ``labels_equal_offline``: the streamed labels equal offline decoding of the recording
  (the recording holds the float32 microvolts that went over LSL). The simulated actions
  are shown on sample times (pause 3.52 s, interval 0.6 s at 125 Hz): an onset exactly
  half-way between two samples is a tie that the stream's timestamps and the file's
  ``round(onset * sfreq)`` may break differently.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _amplifier(name: str, source_id: str, ch_names, sfreq, data_uv, chunk, t_start, ready, done):
    """The amplifier process: publish ``data_uv`` (n_ch, n) from ``t_start`` in real time."""
    import rig.lsl  # noqa: F401
    from rig.lsl import create_eeg_outlet, local_clock

    outlet = create_eeg_outlet(name, list(ch_names), sfreq, source_id=source_id)
    ready.set()
    n = data_uv.shape[1]
    for k in range(0, n, chunk):
        last = min(n, k + chunk) - 1
        due = t_start.value + last / sfreq
        wait = due - local_clock()
        if wait > 0:
            time.sleep(wait)
        outlet.push_chunk(data_uv[:, k : last + 1].T.tolist(), due)
    done.wait(30)  # keep the outlet until the rig is done reading


def _stats(values) -> dict:
    a = np.asarray(values, dtype=float) * 1000.0
    return {
        "n": int(a.size),
        "p50_ms": float(np.percentile(a, 50)),
        "p99_ms": float(np.percentile(a, 99)),
        "max_ms": float(a.max()),
        "mean_ms": float(a.mean()),
    }


def run(quick: bool, chunk: int) -> dict:
    from threadpoolctl import threadpool_limits

    from eeg.decoding import ErrPDecoder
    from eeg.io.base import saps_from_raw
    from eeg.models import load_model, save_model
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import cohort, simulate_session
    from rig.label_text import format_label
    from rig.lsl import pylsl  # rig.lsl sets the loopback LSLAPICFG before pylsl loads
    from rig.online import OnlineDecoder
    from rig.replay import decode_recording

    subject = cohort(5)[1]
    train = simulate_session(subject, "catch", 300, seed=0)
    ep = epochs_from_raw(train)
    known = ep.y >= 0
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench-rig-{uuid.uuid4().hex[:8]}.errp.npz"
    save_model(
        tmp, ErrPDecoder().fit(ep.X[known], ep.y[known]), ch_names=ep.ch_names, sfreq=ep.sfreq
    )
    model = load_model(tmp)
    model.metadata_["source"] = tmp.name
    tmp.unlink()

    n_saps, interval = (40, 0.6) if quick else (200, 0.6)
    raw = simulate_session(subject, "maze", n_saps, seed=11, interval=interval, pause=3.52)
    sfreq = float(raw.info["sfreq"])
    saps = saps_from_raw(raw)

    ctx = mp.get_context("spawn")
    ready, done, t_start = ctx.Event(), ctx.Event(), ctx.Value("d", 0.0)
    eeg_name = f"bench-eeg-{uuid.uuid4().hex[:8]}"
    label_name = f"bench-labels-{uuid.uuid4().hex[:8]}"
    data_uv = (raw.get_data() * 1e6).astype(np.float32)  # what goes over LSL (float32 µV)
    raw._data[:] = data_uv.astype(float) * 1e-6  # so that offline decodes the same numbers
    t_start.value = pylsl.local_clock() + 4.0  # time to start the process and connect
    amp = ctx.Process(
        target=_amplifier,
        args=(eeg_name, eeg_name, raw.ch_names, sfreq, data_uv, chunk, t_start, ready, done),
    )
    amp.start()
    ready.wait(30)

    decoder = OnlineDecoder(model, raw.ch_names, sfreq, lsl_outlet=label_name, source_id=label_name)
    inlet = pylsl.StreamInlet(
        pylsl.resolve_byprop("source_id", eeg_name, 1, 10.0)[0], max_buflen=10
    )
    inlet.open_stream(timeout=10.0)
    label_inlet = pylsl.StreamInlet(pylsl.resolve_byprop("source_id", label_name, 1, 10.0)[0])
    label_inlet.open_stream(timeout=10.0)

    i_end = int(round(0.8 * sfreq))
    end_samples = {int(round(s.onset * sfreq)) + i_end for s in saps}
    arrival: list[float] = []
    received: list[tuple[str, float]] = []
    stop = threading.Event()
    n_total = data_uv.shape[1]

    def display():
        for sap in saps:
            due = t_start.value + sap.onset
            wait = due - pylsl.local_clock()
            if wait > 0:
                time.sleep(wait)
            decoder.push_marker(sap, due)

    def consumer():
        while not stop.is_set():
            sample, _ = label_inlet.pull_sample(timeout=0.2)
            if sample:
                received.append((sample[0], pylsl.local_clock()))

    threads = [threading.Thread(target=display), threading.Thread(target=consumer)]
    for t in threads:
        t.start()
    count = 0
    cpu0, wall0 = os.times(), time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        while count < n_total:
            sample, ts = inlet.pull_sample(timeout=2.0 if count else 20.0)
            if sample is None:
                break
            rows, stamps = [sample], [ts]
            more, more_ts = inlet.pull_chunk(timeout=0.0)
            rows += more
            stamps += more_ts
            now = pylsl.local_clock()
            for j in range(len(rows)):
                if count + j in end_samples:
                    arrival.append(now - stamps[j])
            decoder.push_chunk(np.asarray(rows, dtype=float).T * 1e-6, np.asarray(stamps))
            count += len(rows)
    cpu1, wall1 = os.times(), time.perf_counter()
    threads[0].join()
    time.sleep(0.5)
    stop.set()
    threads[1].join()
    inlet.close_stream()
    label_inlet.close_stream()
    done.set()
    amp.join(10)
    decoder.close()

    labels = decoder.labels
    by_text = {}
    for text, t in received:
        by_text.setdefault(text, t)
    consumer_lat = [
        by_text[format_label(lab)] - lab.window_end
        for lab in labels
        if format_label(lab) in by_text
    ]

    with threadpool_limits(limits=1, user_api="blas"):
        t0 = time.perf_counter()
        offline = decode_recording(raw, model)
        per_sap = [lab.decode_s for lab in offline]
        per_sap_cpu = [lab.decode_cpu_s for lab in offline]
        offline_total = time.perf_counter() - t0
        X = epochs_from_raw(raw).X  # zero-phase epochs of the whole file: the batched reference
        reps = []
        for _ in range(5):
            t0 = time.perf_counter()
            model.decision_function(X)
            reps.append((time.perf_counter() - t0) / len(X))

    equal = [lab.errp for lab in labels] == [lab.errp for lab in offline]
    cpu = (cpu1.user + cpu1.system - cpu0.user - cpu0.system) / (wall1 - wall0)
    return {
        "setup": {
            "saps": n_saps, "interval_s": interval, "sfreq": sfreq, "channels": len(raw.ch_names),
            "chunk_samples": chunk, "stream_s": round(wall1 - wall0, 1), "dropped": len(decoder.dropped),
            "labels": len(labels), "labels_received": len(consumer_lat),
        },
        "label_latency": _stats([lab.latency for lab in labels]),
        "consumer_latency": _stats(consumer_lat) if consumer_lat else None,
        "decode": _stats([lab.decode_s for lab in labels]),
        "decode_cpu": _stats([lab.decode_cpu_s for lab in labels]),
        "reference": {
            "arrival_delay": _stats(arrival),
            "offline_per_sap": _stats(per_sap),
            "offline_per_sap_cpu": _stats(per_sap_cpu),
            "offline_batched_per_epoch_ms": 1000 * float(np.median(reps)),
            "offline_total_s": offline_total,
        },
        "cpu_share_of_one_core": cpu,
        "labels_equal_offline": equal,
        "goals": {"label_latency_p99_ms": 50, "decode_p99_ms": 5},
    }  # fmt: skip


def compare_filters(n_actions: int = 400) -> dict:
    """Why the online path filters a window: AUC and label agreement, on an unseen Maze
    session of S02, of a model trained offline on zero-phase Catch epochs (what the
    platform's decoder jobs store) when the epochs come from

    - ``offline_zero_phase``: the whole recording band-passed zero-phase (the offline
      pipeline, the reference);
    - ``online_window``: the online path (:func:`rig.replay.decode_recording`: the raw
      window up to the epoch's last sample, band-passed zero-phase);
    - ``causal_stream``: a causal IIR run along the whole stream (the usual online filter),
      with the same model, and with a model retrained on causal epochs.
    """
    from scipy.signal import sosfilt, sosfilt_zi
    from sklearn.metrics import roc_auc_score

    from eeg.decoding import ErrPDecoder
    from eeg.io.base import saps_from_raw
    from eeg.models import load_model, save_model
    from eeg.preprocessing import PreprocessingSettings, bandpass_sos, epoch_array, epochs_from_raw
    from eeg.simulate import cohort, simulate_session
    from rig.replay import decode_recording

    settings = PreprocessingSettings()
    subject = cohort(5)[1]
    train = simulate_session(subject, "catch", 600, seed=0)
    test = simulate_session(subject, "maze", n_actions, seed=5)
    ep = epochs_from_raw(train)
    known = ep.y >= 0
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench-rig-{uuid.uuid4().hex[:8]}.errp.npz"
    save_model(
        tmp, ErrPDecoder().fit(ep.X[known], ep.y[known]), ch_names=ep.ch_names, sfreq=ep.sfreq
    )
    model = load_model(tmp)
    tmp.unlink()
    ref = epochs_from_raw(test)
    y, keep = ref.y, ref.y >= 0
    ref_labels = model.predict(ref.X)
    sf = float(test.info["sfreq"])
    sos = bandpass_sos(sf, settings.l_freq, settings.h_freq, settings.filter_order)

    def causal(raw):
        data = raw.get_data()
        out, _ = sosfilt(
            sos, data, axis=-1, zi=sosfilt_zi(sos)[:, None, :] * data[:, 0][None, :, None]
        )
        onsets = np.array([int(round(s.onset * sf)) for s in saps_from_raw(raw)])
        return epoch_array(out, sf, onsets, settings)

    def row(decisions):
        d = np.asarray(decisions)
        return {
            "auc": float(roc_auc_score(y[keep], d[keep])),
            "labels_equal_offline": float(np.mean((d > 0).astype(int) == ref_labels)),
        }

    causal_model = ErrPDecoder().fit(causal(train)[known], ep.y[known])
    return {
        "n_actions": n_actions,
        "offline_zero_phase": row(model.decision_function(ref.X)),
        "online_window": row([lab.decision for lab in decode_recording(test, model)]),
        "causal_stream": row(model.decision_function(causal(test))),
        "causal_stream_causal_model": row(causal_model.decision_function(causal(test))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="40 SAPs instead of 200")
    ap.add_argument("--no-filters", action="store_true", help="skip the filter comparison")
    ap.add_argument("--chunk", type=int, default=4, help="samples per amplifier push (default 4)")
    ap.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "rig_latency.json"
    )
    args = ap.parse_args()
    load_before = os.getloadavg()
    res = run(args.quick, args.chunk)
    if not args.no_filters:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            res["filters"] = compare_filters(120 if args.quick else 400)
    res["machine"] = {
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
    }
    res["command"] = " ".join(["python", "benchmarks/bench_rig_latency.py", *sys.argv[1:]])
    for key in ("label_latency", "consumer_latency", "decode", "decode_cpu"):
        s = res[key]
        if s:
            print(
                f"{key:18s} p50 {s['p50_ms']:7.2f} ms  p99 {s['p99_ms']:7.2f} ms  max {s['max_ms']:7.2f} ms  (n={s['n']})"
            )
    ref = res["reference"]
    print(
        f"{'arrival delay':18s} p50 {ref['arrival_delay']['p50_ms']:7.2f} ms  p99 {ref['arrival_delay']['p99_ms']:7.2f} ms  (reference: transport only)"
    )
    print(
        f"{'offline per SAP':18s} p50 {ref['offline_per_sap']['p50_ms']:7.2f} ms  p99 {ref['offline_per_sap']['p99_ms']:7.2f} ms"
    )
    print(f"offline batched: {ref['offline_batched_per_epoch_ms']:.3f} ms per epoch")
    print(
        f"CPU: {100 * res['cpu_share_of_one_core']:.1f} % of one core; labels equal offline: {res['labels_equal_offline']}"
    )
    for name, row in res.get("filters", {}).items():
        if isinstance(row, dict):
            print(
                f"{name:28s} AUC {row['auc']:.3f}  labels equal offline {100 * row['labels_equal_offline']:.1f} %"
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False), encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
