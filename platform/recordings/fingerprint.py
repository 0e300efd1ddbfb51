"""One session, one recording: what every copy of a session shares, whatever its format.

The duplicate check of file bytes (``Recording.sha256``) misses the same session written
as FIF and as BrainVision (or EDF, CSV): their bytes differ, their signals and events do
not. A recording's *fingerprint* is in two parts:

- ``fingerprint``: SHA-256 of the sampling rate and the EEG channel names (sorted, case
  folded): what every copy has exactly; an indexed column, so the candidates of an upload
  are found by one query;
- ``signal_sketch``: the EEG samples at fixed positions (every :func:`sketch_step` samples
  from the first, at most :data:`SKETCH_POSITIONS` positions, the first
  :data:`SKETCH_CHANNELS` channels in name order),
  quantised to :data:`QUANTUM_V` (0.1 µV, the resolution of BrainVision's and of
  16-bit EDF writers), and the onsets (samples) of the file's events.

Two recordings are the same session (:func:`same_session`) when their fingerprints are
equal, their lengths agree within :data:`LENGTH_SLACK_S`, at least
:data:`MIN_AGREEING` of the sketch's samples both hold agree within
:data:`SAMPLE_TOLERANCE` quanta (a writer's rounding moves a value by one quantum at
most), and their event onsets agree within one sample (BrainVision export puts some
markers one sample early). Two different sessions of the same montage differ by tens of
µV at nearly every position.

Pure functions over an :class:`mne.io.BaseRaw`: no Django.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

QUANTUM_V = 1e-7
"""Resolution of the sketch's samples: 0.1 µV."""
SKETCH_POSITIONS = 96
"""Most sample positions the sketch holds (times every EEG channel)."""
SKETCH_CHANNELS = 64
"""Most EEG channels the sketch holds (the first in name order): a copy has them all."""
SKETCH_EVENTS = 5000
"""Most event onsets the sketch holds (the first ones)."""
SAMPLE_TOLERANCE = 3
"""Quanta two copies' samples may differ by (0.3 µV)."""
MIN_AGREEING = 0.98
"""Fraction of the compared samples that must agree for two recordings to be one session."""
EVENT_AGREEING = 0.95
"""Fraction of the event onsets that must agree (within one sample)."""
LENGTH_SLACK_S = 2.0
"""Seconds two copies' lengths may differ by (EDF pads its last data record)."""


def sketch_step(sfreq: float) -> int:
    """Samples between two positions of the sketch: 3.7 s of data, whatever the length (so
    a copy padded at the end has the same positions)."""
    return max(1, int(round(3.7 * float(sfreq))))


def fingerprint_key(sfreq: float, eeg_names: list[str]) -> str:
    """SHA-256 of the sampling rate (to 1 mHz) and the sorted, case-folded EEG names."""
    text = json.dumps([round(float(sfreq), 3), sorted(n.strip().lower() for n in eeg_names)])
    return hashlib.sha256(text.encode()).hexdigest()


def compute(raw, event_onsets_s: list[float]) -> tuple[str, dict]:
    """``(fingerprint, signal_sketch)`` of a recording.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        Volts; read lazily (only the sketch's samples are read).
    event_onsets_s : list of float
        The file's event onsets, s from the first sample.
    """
    import mne

    sfreq = float(raw.info["sfreq"])
    picks = list(mne.pick_types(raw.info, eeg=True, exclude=[]))
    names = [raw.ch_names[i] for i in picks]
    order = [p for _, p in sorted(zip((n.lower() for n in names), picks, strict=True))]
    order = order[:SKETCH_CHANNELS]
    step = sketch_step(sfreq)
    positions = list(range(0, raw.n_times, step))[:SKETCH_POSITIONS]
    values = []
    for position in positions:
        column = raw.get_data(picks=order, start=position, stop=position + 1)[:, 0]
        values.append([int(v) for v in np.rint(column / QUANTUM_V)])
    onsets = sorted({int(round(float(t) * sfreq)) for t in event_onsets_s})[:SKETCH_EVENTS]
    sketch = {
        "step": step,
        "n_times": int(raw.n_times),
        "values": values,
        "events": onsets,
        "n_events": len({int(round(float(t) * sfreq)) for t in event_onsets_s}),
    }
    return fingerprint_key(sfreq, names), sketch


def same_session(a: dict, b: dict, sfreq: float) -> bool:
    """Whether two signal sketches (of recordings with one fingerprint, sampled at ``sfreq``)
    are copies of one session (see the module docstring)."""
    if not a or not b or a.get("step") != b.get("step"):
        return False
    if abs(int(a["n_times"]) - int(b["n_times"])) > LENGTH_SLACK_S * sfreq:
        return False
    # positions both hold, away from the end (a padded copy's last record)
    shortest = min(int(a["n_times"]), int(b["n_times"])) - LENGTH_SLACK_S * sfreq
    usable = [i for i in range(min(len(a["values"]), len(b["values"]))) if i * a["step"] < shortest]
    if not usable:
        usable = list(range(min(len(a["values"]), len(b["values"]))))
    if not usable:
        return False
    va = np.array([a["values"][i] for i in usable], dtype=np.int64)
    vb = np.array([b["values"][i] for i in usable], dtype=np.int64)
    if va.shape != vb.shape or va.size == 0:
        return False
    if float(np.mean(np.abs(va - vb) <= SAMPLE_TOLERANCE)) < MIN_AGREEING:
        return False
    return _events_agree(a.get("events", []), b.get("events", []), a, b)


def _events_agree(ea: list[int], eb: list[int], a: dict, b: dict) -> bool:
    na, nb = int(a.get("n_events", len(ea))), int(b.get("n_events", len(eb)))
    if na == 0 and nb == 0:
        return True
    if max(na, nb) == 0 or min(na, nb) / max(na, nb) < EVENT_AGREEING:
        return False
    ea_arr, eb_arr = np.asarray(ea, dtype=np.int64), np.asarray(eb, dtype=np.int64)
    if ea_arr.size == 0 or eb_arr.size == 0:
        return False
    if ea_arr.size > eb_arr.size:
        ea_arr, eb_arr = eb_arr, ea_arr
    index = (
        np.clip(np.searchsorted(eb_arr, ea_arr), 1, eb_arr.size - 1) if eb_arr.size > 1 else None
    )
    if index is None:
        nearest = np.abs(ea_arr - eb_arr[0])
    else:
        nearest = np.minimum(np.abs(ea_arr - eb_arr[index - 1]), np.abs(ea_arr - eb_arr[index]))
    matched = float(np.mean(nearest <= 1))
    return matched * ea_arr.size / max(ea_arr.size, eb_arr.size) >= EVENT_AGREEING
