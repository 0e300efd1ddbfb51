"""What the session page shows: channel quality, marker timeline and error-minus-correct
average, and the page's averages with bands, spectrum and topography of the whole recording
(all computed once at upload, in the reader's child: :func:`upload_summary`), and the raw
pages and per-channel figures (computed on view from the stored file, a part at a time).
Pure functions of an MNE ``Raw`` (no Django)."""

from __future__ import annotations

import functools
import logging
import warnings

import numpy as np

from eeg import stats as eeg_stats

MAX_MARKERS = 200_000
"""Most SAP markers one recording may hold (a day of one action every 1.5 s is 57 600)."""


@functools.lru_cache(maxsize=1)
def _montage_positions() -> dict:
    """The standard 10-05 positions (read once: the confined reader cannot open MNE's
    montage files after its start)."""
    import mne

    with warnings.catch_warnings():  # MNE 1.13 renames it colin27_1005; the same positions
        warnings.simplefilter("ignore", FutureWarning)
        montage = mne.channels.make_standard_montage("standard_1005")
    return {k.lower(): v for k, v in montage.get_positions()["ch_pos"].items()}


def _figure(compute, raw):
    """A figure of the session page, or None where this recording cannot give it (too short
    for an epoch, ...): the page then says it is missing, the upload is not refused."""
    try:
        return compute(raw)
    except (ValueError, RuntimeError, IndexError, ZeroDivisionError) as error:
        logging.getLogger(__name__).info("%s not computed: %r", compute.__name__, error)
        return None


def upload_summary(raw) -> dict:
    """Everything the platform keeps about a recording besides its file, computed where it
    was read (the web process never loads a whole recording).

    Returns
    -------
    summary : dict
        ``sfreq``, ``ch_names``, ``eeg_names``, ``duration_s``, ``meas_date`` (ISO text or
        None), ``games`` (of the SAP markers), ``n_markers``, ``n_errors`` and ``report``
        (channel quality, timeline, error-minus-correct average, and ``views``: the session
        page's averages with bands, spectrum and topography of the whole recording).

    Raises
    ------
    eeg.io.RecordingError
        More than :data:`MAX_MARKERS` markers.
    """
    import mne

    from eeg.io import RecordingError, saps_from_raw

    saps = saps_from_raw(raw)
    if len(saps) > MAX_MARKERS:
        raise RecordingError(
            (raw.filenames or [None])[0], f"holds more than {MAX_MARKERS} SAP markers"
        )
    meas_date = raw.info.get("meas_date")
    quality = channel_quality(raw)
    report = {
        "checks": "passed",
        "channel_quality": quality.pop("rows"),
        "quality_summary": quality,
        "timeline": marker_timeline(saps),
        "erp": error_minus_correct(raw) if saps else None,
        "dropped_markers": 0,
        "views": {
            "erp": _figure(erp_with_bands, raw) if saps else None,
            "spectrum": _figure(power_spectrum, raw),
            "topography": _figure(topography_data, raw) if saps else None,
        },
    }
    return {
        "sfreq": float(raw.info["sfreq"]),
        "ch_names": list(raw.ch_names),
        "eeg_names": [raw.ch_names[i] for i in mne.pick_types(raw.info, eeg=True, exclude=[])],
        "duration_s": float(raw.times[-1]),
        "meas_date": meas_date.isoformat() if meas_date is not None else None,
        "games": sorted({sap.game for sap in saps}),
        "n_markers": len(saps),
        "n_errors": sum(1 for sap in saps if sap.is_error),
        "report": report,
    }


FRONTOCENTRAL = ("Fz", "FCz", "Cz", "FC1", "FC2")
"""Channels averaged for the ErrP waveform (the fronto-central mean), where the error
negativity and positivity are largest: the midline and its symmetric neighbours, every one
present used."""
FRONTOCENTRAL_PAIRS = (("FC1", "FC2"), ("F1", "F2"), ("C1", "C2"), ("F3", "F4"), ("C3", "C4"))
"""Where none of :data:`FRONTOCENTRAL` is recorded: symmetric left/right pairs, a pair only
when both sides are present (never C3 without C4)."""


def frontocentral(names) -> tuple[list[str], str]:
    """The channels of the fronto-central mean among ``names`` (matched in any case, returned
    as the recording spells them) and a sentence saying which were used and why.

    ``([], sentence)`` when the recording has none of them (the page asks for a channel)."""
    by_lower = {}
    for name in names:
        by_lower.setdefault(str(name).lower(), str(name))
    present = [by_lower[n.lower()] for n in FRONTOCENTRAL if n.lower() in by_lower]
    if present:
        missing = [n for n in FRONTOCENTRAL if n.lower() not in by_lower]
        note = f"mean of {', '.join(present)}"
        if missing:
            note += f" ({', '.join(missing)} not in this recording)"
        return present, note
    pairs = [
        [by_lower[a.lower()], by_lower[b.lower()]]
        for a, b in FRONTOCENTRAL_PAIRS
        if a.lower() in by_lower and b.lower() in by_lower
    ]
    if pairs:
        used = [n for pair in pairs for n in pair]
        return used, (
            f"mean of {', '.join(used)}: none of {', '.join(FRONTOCENTRAL)} is in this "
            "recording, so symmetric pairs around them are used"
        )
    return [], f"none of {', '.join(FRONTOCENTRAL)} nor a symmetric pair is in this recording"


def channel_quality(raw) -> dict:
    """Channel quality by robust statistics across channels (:func:`eeg.quality.channel_quality`:
    flat, noisy, line noise or ok, with the reason), measured after a 1 Hz high-pass so slow
    drift does not count as noise. Returns ``{"rows": [...], "median_sd_uv", "line_freq",
    "median_line_db"}``."""
    import mne

    from eeg.quality import channel_quality as judge_channels

    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    data = raw.get_data(picks=picks) * 1e6
    data = mne.filter.filter_data(data, raw.info["sfreq"], 1.0, None, verbose="error")
    return judge_channels(data, [raw.ch_names[i] for i in picks], float(raw.info["sfreq"]))


def quality_of(report: dict) -> dict:
    """The channel quality a stored ``report`` shows: as judged at upload, or, for a report
    stored before the robust rules (rows without a ``reason``), judged again from its stored
    SDs by the same rules (line noise was not measured then, and the summary says so)."""
    from eeg.quality import judge

    rows = list(report.get("channel_quality") or [])
    summary = dict(report.get("quality_summary") or {})
    if rows and any("reason" not in row for row in rows):
        rows = judge([r["channel"] for r in rows], [float(r["std_uv"]) for r in rows])
        sds = sorted(r["std_uv"] for r in rows)
        summary = {
            "median_sd_uv": float(np.median(sds)),
            "line_freq": None,
            "median_line_db": None,
            "note": "judged again from the SDs stored at upload; line noise was not measured",
        }
    return {"rows": rows, **summary}


def marker_timeline(saps) -> list[dict]:
    """``[{t, outcome}]`` per SAP, for the timeline strip of the session page."""
    return [{"t": round(float(s.onset), 3), "outcome": s.outcome} for s in saps]


def error_minus_correct(raw) -> dict | None:
    """Grand averages of error and correct epochs at fronto-central channels, in µV.

    Returns None when the session lacks either class. Uses the decoder's own preprocessing
    (band-pass 0.5-40 Hz, 0.2 s baseline) so the page shows what the decoder sees.
    """
    from eeg.preprocessing import PreprocessingSettings, epochs_from_raw

    present = frontocentral(raw.ch_names)[0]
    if not present:
        return None
    settings = PreprocessingSettings(tmin=-0.2, tmax=0.8)
    epochs = epochs_from_raw(raw, settings, picks=present)
    y = np.asarray(epochs.y)
    if not (y == 1).any() or not (y == 0).any():
        return None
    X = epochs.X.mean(axis=1) * 1e6  # mean over the chosen channels, µV
    error, correct = X[y == 1].mean(axis=0), X[y == 0].mean(axis=0)
    return {
        "channels": present,
        "times_ms": [round(float(t) * 1000, 1) for t in epochs.times],
        "error_uv": [round(float(v), 3) for v in error],
        "correct_uv": [round(float(v), 3) for v in correct],
        "difference_uv": [
            round(float(v), 3) for v in eeg_stats.error_minus_correct(X, y == 1, y == 0)
        ],
        "n_error": int((y == 1).sum()),
        "n_correct": int((y == 0).sum()),
    }


# --------------------------------------------------------------------------- session views
RAW_WINDOW_S = 10.0
"""Seconds of signal one page of the raw view shows."""
TOPO_WINDOW_MS = (200, 400)
"""Default window of the ErrP topography (ms after the action): where error - correct peaks."""
EPOCH_MS = (-200, 800)
"""The epoch of the session page's averages and topography (ms around the action)."""
TOPO_BIN_MS = 20
"""The topography's time resolution: each channel's averages are kept as means over 20 ms
bins (51 over the epoch, whatever the sampling rate: the report stays small), and a
window takes the bins whose centres it covers."""
SPECTRUM_CHANNELS_AT_ONCE = 8
"""Channels read from the file per step of the power spectrum (bounds its memory)."""
CLASSES = ("commission", "omission", "correct")
"""The outcomes averaged apart on the session page (errors are never pooled there)."""
RAW_FILTERS = {
    "hp1": (1.0, None, "high-pass 1 Hz"),
    "1-40": (1.0, 40.0, "band-pass 1–40 Hz"),
    "1-10": (1.0, 10.0, "band-pass 1–10 Hz"),
    "off": (None, None, "none (median removed)"),
}
"""The raw view's display filters: ``key -> (low Hz, high Hz, words)``."""


def _epochs(raw, picks):
    from eeg.preprocessing import PreprocessingSettings, epochs_from_raw

    settings = PreprocessingSettings(tmin=EPOCH_MS[0] / 1000, tmax=EPOCH_MS[1] / 1000)
    return epochs_from_raw(raw, settings, picks=picks)


def _rounded(values, digits: int = 3) -> list[float]:
    return [round(float(v), digits) for v in values]


def _mean_band(rows: np.ndarray) -> tuple[list[float], list[float]]:
    """The mean of ``rows`` and its 95 % confidence half-width (1.96 standard errors; 0 for
    a single row)."""
    mean = rows.mean(axis=0)
    sem = rows.std(axis=0, ddof=1) / np.sqrt(len(rows)) if len(rows) > 1 else 0 * mean
    return _rounded(mean), _rounded(1.96 * sem)


def erp_with_bands(raw, channel: str | None = None) -> dict | None:
    """Commission, omission and correct averages with 95 % confidence bands (1.96 standard
    errors) and each error class minus correct, at one ``channel`` or (None) the
    fronto-central mean (:func:`frontocentral`); n per class, the epochs dropped and why.

    ``classes`` holds the outcomes present (``{"n", "mean_uv", "ci_uv"}``), ``differences``
    each error class present minus correct. ``times_ms`` is empty when the session lacks
    correct actions or errors of both kinds. None when no channel can be averaged."""
    if channel:
        picks, note = [channel], f"channel {channel}"
    else:
        picks, note = frontocentral(raw.ch_names)
    if not picks:
        return None
    epochs = _epochs(raw, picks)
    outcomes = np.array([sap.outcome for sap in epochs.saps])
    dropped = [
        {"t": round(float(sap.onset or 0.0), 3), "outcome": sap.outcome, "reason": reason}
        for sap, reason in epochs.dropped
    ]
    counts = {name: int((outcomes == name).sum()) for name in CLASSES}
    result = {
        "channels": picks,
        "note": note,
        "counts": counts,
        "n_error": counts["commission"] + counts["omission"],
        "n_correct": counts["correct"],
        "dropped": dropped,
        "times_ms": [],
        "classes": {},
        "differences": {},
    }
    if not counts["correct"] or not result["n_error"]:
        return result
    X = epochs.X.mean(axis=1) * 1e6  # mean over the chosen channels, µV
    for name in CLASSES:
        if counts[name]:
            mean, ci = _mean_band(X[outcomes == name])
            result["classes"][name] = {"n": counts[name], "mean_uv": mean, "ci_uv": ci}
    is_correct = outcomes == "correct"
    for name in ("commission", "omission"):
        if counts[name]:
            difference = eeg_stats.error_minus_correct(X, outcomes == name, is_correct)
            result["differences"][name] = _rounded(difference)
    result["times_ms"] = [round(float(t) * 1000, 1) for t in epochs.times]
    return result


def power_spectrum(raw, channel: str | None = None) -> dict:
    """Welch power spectral density, 1-45 Hz, in dB re 1 µV²/Hz: of every EEG channel
    (``by_channel``), their median, and (:func:`spectrum_at`) ``channel`` or, None, the
    fronto-central mean."""
    import mne

    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    sfreq = float(raw.info["sfreq"])
    n_fft = int(min(raw.n_times, 2 ** int(np.log2(sfreq * 2))))
    spectra = []
    # A few channels at a time: a long recording is never in memory whole (Welch is per
    # channel, so the numbers are those of all channels at once).
    for first in range(0, len(picks), SPECTRUM_CHANNELS_AT_ONCE):
        data = raw.get_data(picks=picks[first : first + SPECTRUM_CHANNELS_AT_ONCE]) * 1e6
        psd, freqs = mne.time_frequency.psd_array_welch(
            data, sfreq, fmin=1.0, fmax=min(45.0, sfreq / 2 - 1), n_fft=n_fft, verbose="error"
        )
        spectra.append(psd)
    db = 10 * np.log10(np.maximum(np.concatenate(spectra), 1e-12))
    names = [raw.ch_names[i] for i in picks]
    spectrum = {
        "freqs": [round(float(f), 2) for f in freqs],
        "median_db": [round(float(v), 2) for v in np.median(db, axis=0)],
        "by_channel": {
            name: [round(float(v), 2) for v in row] for name, row in zip(names, db, strict=True)
        },
    }
    return spectrum_at(spectrum, channel)


def spectrum_at(spectrum: dict, channel: str | None) -> dict:
    """The spectrum of :func:`power_spectrum` at ``channel`` or (None) at the fronto-central
    mean: the mean *power* of its channels, in dB (from ``by_channel``, computed with the
    rest: nothing is read again). ``channel`` says which, ``note`` how."""
    by_channel = spectrum.get("by_channel") or {}
    if channel is not None and channel in by_channel:
        return {**spectrum, "channel": channel, "channel_db": by_channel[channel], "note": ""}
    picks, note = frontocentral(list(by_channel))
    if not picks:  # no fronto-central channel: the first channel, said so
        first = next(iter(by_channel), None)
        if first is None:
            return {**spectrum, "channel": "—", "channel_db": [], "note": note}
        return {**spectrum, "channel": first, "channel_db": by_channel[first],
                "note": f"{note}: {first} shown"}  # fmt: skip
    power = np.mean([10 ** (np.asarray(by_channel[n]) / 10) for n in picks], axis=0)
    return {
        **spectrum,
        "channel": "fronto-central mean",
        "channel_db": _rounded(10 * np.log10(power), 2),
        "note": f"{note}; the mean of their power",
    }


def raw_window(
    raw,
    start_s: float,
    span_s: float = RAW_WINDOW_S,
    max_points: int = 800,
    filter_key: str = "hp1",
) -> dict:
    """``span_s`` seconds of every EEG channel from ``start_s`` (clamped into the recording),
    filtered for display by :data:`RAW_FILTERS` ``[filter_key]`` (a band's upper edge at or
    over the Nyquist frequency is left out, and ``filter`` says so), decimated to at most
    ``max_points`` per channel, with the markers inside the window."""
    import mne

    from eeg.io import saps_from_raw

    low, high, words = RAW_FILTERS[filter_key]
    duration = float(raw.times[-1])
    span_s = float(min(max(span_s, 1.0), 60.0))
    start_s = float(min(max(start_s, 0.0), max(duration - span_s, 0.0)))
    sfreq = float(raw.info["sfreq"])
    if high is not None and high >= sfreq / 2:
        high, words = None, f"high-pass {low:g} Hz ({words}: {high:g} Hz is over the Nyquist)"
    first, last = int(start_s * sfreq), int(min(start_s + span_s, duration) * sfreq) + 1
    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    # The filter's edges fall outside the window: MNE's filter for a 1 Hz edge is 3.3 s long.
    pad = int(sfreq * 3.5) if low is not None else 0
    lo, hi = max(first - pad, 0), min(last + pad, raw.n_times)
    data = raw.get_data(picks=picks, start=lo, stop=hi) * 1e6
    if low is not None:
        data = mne.filter.filter_data(data, sfreq, low, high, verbose="error")
    data = data[:, first - lo : first - lo + (last - first)]
    if low is None:
        data = data - np.median(data, axis=1, keepdims=True)
    step = max(1, int(np.ceil(data.shape[1] / max_points)))
    times = (first + np.arange(0, data.shape[1], step)) / sfreq
    markers = [
        {"t": round(float(s.onset), 3), "outcome": s.outcome}
        for s in saps_from_raw(raw)
        if start_s <= s.onset <= start_s + span_s
    ]
    return {
        "start_s": start_s,
        "span_s": span_s,
        "duration_s": duration,
        "filter": words,
        "times": [round(float(t), 3) for t in times],
        "channels": [
            {"name": raw.ch_names[i], "uv": [round(float(v), 2) for v in row[::step]]}
            for i, row in zip(picks, data, strict=True)
        ],
        "markers": markers,
    }


def topography_data(raw) -> dict | None:
    """What any window's topography needs: each EEG channel with a known position (standard
    10-05 montage) projected on the head (:func:`eeg.topomap.project`), and per outcome
    (:data:`CLASSES`) the average of every such channel over the epoch (µV, at most
    :data:`TOPO_BIN_MS` bins, ``times_ms`` their centres). None when no channel has a known position or the
    session lacks errors or correct actions."""
    import mne

    from eeg.topomap import project

    names = [raw.ch_names[i] for i in mne.pick_types(raw.info, eeg=True, exclude=[])]
    lower = _montage_positions()
    placed = [n for n in names if n.lower() in lower]
    if not placed:
        return None
    epochs = _epochs(raw, placed)
    outcomes = np.array([sap.outcome for sap in epochs.saps])
    if not (outcomes == "correct").any() or not np.isin(outcomes, ["commission", "omission"]).any():
        return None
    # Bin b holds the samples nearest its centre EPOCH_MS[0] + b * TOPO_BIN_MS.
    bins = np.rint((epochs.times * 1000 - EPOCH_MS[0]) / TOPO_BIN_MS).astype(int)
    n_bins = int(bins.max()) + 1
    per_bin = np.bincount(bins, minlength=n_bins)
    filled = per_bin > 0
    xy = project([lower[n.lower()] for n in placed])
    classes = {}
    for name in CLASSES:
        rows = epochs.X[outcomes == name]
        if len(rows):
            mean = rows.mean(axis=0) * 1e6  # channels x samples
            binned = np.stack([np.bincount(bins, row, n_bins) for row in mean])
            binned = binned[:, filled] / per_bin[filled]
            classes[name] = {"n": len(rows), "uv": [_rounded(row, 2) for row in binned]}
    return {
        "names": placed,
        "xy": [[round(float(x), 4), round(float(y), 4)] for x, y in xy],
        "times_ms": [float(EPOCH_MS[0] + b * TOPO_BIN_MS) for b in np.flatnonzero(filled)],
        "classes": classes,
    }


TOPO_ERRORS = {
    "errors": ("commission", "omission"),
    "commission": ("commission",),
    "omission": ("omission",),
}
"""The topography's error classes (minus correct): both together, or one."""


def topography_at(
    data: dict, from_ms: float, to_ms: float, *, errors: str = "errors", size: int = 64
) -> dict:
    """The :data:`TOPO_ERRORS` ``[errors]`` classes (together, weighted by their n) minus
    correct, mean over ``from_ms``-``to_ms`` per channel, and its interpolation on the head
    (:func:`eeg.topomap.interpolate`; ``grid`` None with fewer than three channels).

    Raises
    ------
    ValueError
        No stored time point falls within the window, or the session has no error of the
        class asked for."""
    from eeg.topomap import interpolate

    times = np.asarray(data["times_ms"], dtype=float)
    inside = (times >= from_ms) & (times <= to_ms)
    if not inside.any():
        raise ValueError(
            f"no time point between {from_ms:g} and {to_ms:g} ms (the topography's time points "
            f"are every {TOPO_BIN_MS} ms from {EPOCH_MS[0]} ms)"
        )
    classes = data["classes"]
    chosen = [classes[c] for c in TOPO_ERRORS[errors] if c in classes]
    n_error = sum(c["n"] for c in chosen)
    if not n_error:
        raise ValueError(f"this session has no {errors} error")
    error = sum(np.asarray(c["uv"]) * c["n"] for c in chosen) / n_error
    diff = (error - np.asarray(classes["correct"]["uv"]))[:, inside].mean(axis=1)
    points = [
        {"name": name, "x": x, "y": y, "uv": round(float(v), 3)}
        for name, (x, y), v in zip(data["names"], data["xy"], diff, strict=True)
    ]
    grid = centres = None
    if len(points) >= 3:
        centres, grid = interpolate(data["xy"], diff, size=size)
    return {
        "window_ms": [from_ms, to_ms],
        "points": points,
        "centres": None if centres is None else centres.tolist(),
        "grid": None if grid is None else grid.tolist(),
        "errors": errors,
        "n_error": n_error,
        "n_correct": classes["correct"]["n"],
        "n_times": int(inside.sum()),
    }


FORMAT_LABELS = {
    "fif": "FIF",
    "edf": "EDF/EDF+",
    "bdf": "BDF/BDF+",
    "gdf": "GDF",
    "brainvision": "BrainVision",
    "eeglab": "EEGLAB",
    "xdf": "XDF",
}
"""What people call each stored ``file_format`` (a CSV's name depends on its dialect)."""
CSV_DIALECT_LABELS = {"openvibe": "OpenViBE CSV", "brainflow": "BrainFlow CSV"}


def csv_dialect_of(head: bytes) -> str:
    """``"openvibe"`` or ``"brainflow"``: a CSV's dialect from its first bytes, by the one
    table of recording files (:func:`eeg.io.suffixes.csv_dialect_of`)."""
    from eeg.io.suffixes import csv_dialect_of as dialect

    return dialect(head)


def format_label(file_format: str, head: bytes | None = None) -> str:
    """How the session page names a stored recording's format: a CSV by its dialect (from
    ``head``, the original's first bytes; "CSV (dialect unknown)" without them)."""
    if file_format in ("csv", "openvibe", "brainflow"):
        if file_format != "csv":
            return CSV_DIALECT_LABELS[file_format]
        if head is None:
            return "CSV (dialect unknown)"
        return CSV_DIALECT_LABELS[csv_dialect_of(head)]
    return FORMAT_LABELS.get(file_format, file_format.upper() or "unknown")
