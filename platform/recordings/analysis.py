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
    report = {
        "checks": "passed",
        "channel_quality": channel_quality(raw),
        "timeline": marker_timeline(saps),
        "erp": error_minus_correct(raw) if saps else None,
        "dropped_markers": 0,
        "views": {
            "erp": _figure(erp_with_bands, raw) if saps else None,
            "spectrum": _figure(power_spectrum, raw),
            "topography": _figure(errp_topography, raw) if saps else None,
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


FLAT_VOLTS = 0.5e-6
"""A channel whose standard deviation is below 0.5 µV carries no EEG (disconnected / flat)."""
NOISY_FACTOR = 5.0
"""A channel whose robust amplitude is this many times the montage median is noisy."""
FRONTOCENTRAL = ("FCz", "Cz", "Fz", "FC1", "FC2", "C3", "C4", "F3", "F4")
"""Channels averaged for the ErrP waveform, where the error negativity is largest; the first
ones present are used."""


def channel_quality(raw) -> list[dict]:
    """Per-channel standard deviation (µV) and a ``flat`` / ``noisy`` / ``ok`` verdict.

    Amplitudes are measured after a 1 Hz high-pass so slow drift does not count as noise.
    """
    import mne

    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    data = raw.get_data(picks=picks)
    data = mne.filter.filter_data(data, raw.info["sfreq"], 1.0, None, verbose="error")
    std = data.std(axis=1)
    median = float(np.median(std)) or 1e-12
    rows = []
    for index, value in zip(picks, std, strict=True):
        verdict = (
            "flat" if value < FLAT_VOLTS else "noisy" if value > NOISY_FACTOR * median else "ok"
        )
        rows.append(
            {
                "channel": raw.ch_names[index],
                "std_uv": round(float(value) * 1e6, 2),
                "verdict": verdict,
            }
        )
    return rows


def marker_timeline(saps) -> list[dict]:
    """``[{t, outcome}]`` per SAP, for the timeline strip of the session page."""
    return [{"t": round(float(s.onset), 3), "outcome": s.outcome} for s in saps]


def error_minus_correct(raw) -> dict | None:
    """Grand averages of error and correct epochs at fronto-central channels, in µV.

    Returns None when the session lacks either class. Uses the decoder's own preprocessing
    (band-pass 0.5-40 Hz, 0.2 s baseline) so the page shows what the decoder sees.
    """
    from eeg.preprocessing import PreprocessingSettings, epochs_from_raw

    present = [name for name in FRONTOCENTRAL if name in raw.ch_names][:3]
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
        "difference_uv": [round(float(v), 3) for v in error - correct],
        "n_error": int((y == 1).sum()),
        "n_correct": int((y == 0).sum()),
    }


# --------------------------------------------------------------------------- session views
RAW_WINDOW_S = 10.0
"""Seconds of signal one page of the raw view shows."""
TOPO_WINDOW_S = (0.2, 0.4)
"""Window of the ErrP topography (s after the action): where error - correct peaks."""
SPECTRUM_CHANNELS_AT_ONCE = 8
"""Channels read from the file per step of the power spectrum (bounds its memory)."""


def _epochs(raw, picks):
    from eeg.preprocessing import PreprocessingSettings, epochs_from_raw

    return epochs_from_raw(raw, PreprocessingSettings(tmin=-0.2, tmax=0.8), picks=picks)


def erp_with_bands(raw, channel: str | None = None) -> dict | None:
    """Error and correct averages with 95 % confidence bands (1.96 standard errors), at one
    ``channel`` or (None) the mean of the fronto-central ones; the epochs dropped and why.
    None when the session lacks either class."""
    picks = [channel] if channel else [n for n in FRONTOCENTRAL if n in raw.ch_names][:3]
    if not picks:
        return None
    epochs = _epochs(raw, picks)
    y = np.asarray(epochs.y)
    dropped = [
        {"t": round(float(sap.onset or 0.0), 3), "outcome": sap.outcome, "reason": reason}
        for sap, reason in epochs.dropped
    ]
    if not (y == 1).any() or not (y == 0).any():
        return {"channels": picks, "dropped": dropped, "n_error": int((y == 1).sum()),
                "n_correct": int((y == 0).sum()), "times_ms": []}  # fmt: skip
    X = epochs.X.mean(axis=1) * 1e6

    def mean_band(rows):
        mean = rows.mean(axis=0)
        sem = rows.std(axis=0, ddof=1) / np.sqrt(len(rows)) if len(rows) > 1 else 0 * mean
        return [round(float(v), 3) for v in mean], [round(float(v), 3) for v in 1.96 * sem]

    error, error_ci = mean_band(X[y == 1])
    correct, correct_ci = mean_band(X[y == 0])
    return {
        "channels": picks,
        "times_ms": [round(float(t) * 1000, 1) for t in epochs.times],
        "error_uv": error,
        "error_ci_uv": error_ci,
        "correct_uv": correct,
        "correct_ci_uv": correct_ci,
        "difference_uv": [round(a - b, 3) for a, b in zip(error, correct, strict=True)],
        "n_error": int((y == 1).sum()),
        "n_correct": int((y == 0).sum()),
        "dropped": dropped,
    }


def power_spectrum(raw, channel: str | None = None) -> dict:
    """Welch power spectral density, 1-45 Hz, in dB re 1 µV²/Hz: of ``channel`` (or the first
    EEG channel) and the median over every EEG channel."""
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
    index = names.index(channel) if channel in names else 0
    return {
        "freqs": [round(float(f), 2) for f in freqs],
        "channel": names[index],
        "channel_db": [round(float(v), 2) for v in db[index]],
        "median_db": [round(float(v), 2) for v in np.median(db, axis=0)],
        "by_channel": {
            name: [round(float(v), 2) for v in row] for name, row in zip(names, db, strict=True)
        },
    }


def spectrum_at(spectrum: dict, channel: str | None) -> dict:
    """The spectrum of :func:`power_spectrum` shown at another ``channel`` (from its
    ``by_channel``, computed with the rest: nothing is read again)."""
    by_channel = spectrum.get("by_channel") or {}
    if channel is None or channel not in by_channel:
        return spectrum
    return {**spectrum, "channel": channel, "channel_db": by_channel[channel]}


def raw_window(raw, start_s: float, span_s: float = RAW_WINDOW_S, max_points: int = 800) -> dict:
    """``span_s`` seconds of every EEG channel from ``start_s`` (clamped into the recording),
    high-passed at 1 Hz for display, decimated to at most ``max_points`` per channel, with
    the markers inside the window."""
    import mne

    from eeg.io import saps_from_raw

    duration = float(raw.times[-1])
    span_s = float(min(max(span_s, 1.0), 60.0))
    start_s = float(min(max(start_s, 0.0), max(duration - span_s, 0.0)))
    sfreq = float(raw.info["sfreq"])
    first, last = int(start_s * sfreq), int(min(start_s + span_s, duration) * sfreq) + 1
    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    pad = int(sfreq)  # a second each side, so the filter's edges fall outside the window
    lo, hi = max(first - pad, 0), min(last + pad, raw.n_times)
    data = raw.get_data(picks=picks, start=lo, stop=hi) * 1e6
    data = mne.filter.filter_data(data, sfreq, 1.0, None, verbose="error")[
        :, first - lo : first - lo + (last - first)
    ]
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
        "times": [round(float(t), 3) for t in times],
        "channels": [
            {"name": raw.ch_names[i], "uv": [round(float(v), 2) for v in row[::step]]}
            for i, row in zip(picks, data, strict=True)
        ],
        "markers": markers,
    }


def errp_topography(raw) -> dict | None:
    """Mean error - correct amplitude (µV) per EEG channel in :data:`TOPO_WINDOW_S`, with each
    channel's position on the head (standard 10-05 montage, azimuthal projection, unit
    circle). None when a class is missing or no channel has a known position."""
    import mne

    names = [raw.ch_names[i] for i in mne.pick_types(raw.info, eeg=True, exclude=[])]
    lower = _montage_positions()
    placed = [n for n in names if n.lower() in lower]
    if not placed:
        return None
    epochs = _epochs(raw, placed)
    y = np.asarray(epochs.y)
    if not (y == 1).any() or not (y == 0).any():
        return None
    window = (epochs.times >= TOPO_WINDOW_S[0]) & (epochs.times <= TOPO_WINDOW_S[1])
    diff = (epochs.X[y == 1].mean(axis=0) - epochs.X[y == 0].mean(axis=0))[:, window].mean(axis=1)
    points = []
    for name, value in zip(placed, diff * 1e6, strict=True):
        x, yy, z = lower[name.lower()]
        radius = np.sqrt(x * x + yy * yy + z * z) or 1.0
        theta = np.arccos(np.clip(z / radius, -1, 1))  # from the vertex
        phi = np.arctan2(yy, x)
        r = theta / (np.pi / 2) * 0.85  # the ear-line (90 degrees from Cz) at 0.85
        points.append(
            {"name": name, "x": float(r * np.cos(phi)), "y": float(r * np.sin(phi)), "uv": round(float(value), 3)}
        )  # fmt: skip
    return {
        "window_ms": [int(TOPO_WINDOW_S[0] * 1000), int(TOPO_WINDOW_S[1] * 1000)],
        "points": points,
    }
