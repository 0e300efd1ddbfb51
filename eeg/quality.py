"""Channel quality from robust statistics across the channels of one recording.

Each EEG channel is measured (its standard deviation after a 1 Hz high-pass, and how far its
mains peak stands above the neighbouring frequencies) and judged against the *median* channel
with the median absolute deviation (MAD) as the spread, so one or two bad channels cannot
hide themselves by inflating the reference, as a mean and standard deviation would let them:

- ``flat``: SD under :data:`FLAT_UV` µV, or under :data:`FLAT_RATIO` of the median channel;
- ``noisy``: SD over :data:`NOISY_RATIO` times the median channel, or a robust z over
  :data:`NOISY_Z` of its robust amplitude (1.4826 x the MAD over time, which a few blinks
  do not raise; the MAD across channels floored at :data:`MAD_FLOOR` of the median, so
  near-identical channels do not make a small difference look huge);
- ``line noise``: the mains peak (50 or 60 Hz, the one standing highest on some channel)
  :data:`LINE_EXCESS_DB` dB or more above the median channel's peak (and above 5
  robust spreads);
- ``ok`` otherwise. Every verdict but ``ok`` comes with its reason in words.

Pure numpy/scipy (no MNE, no Django).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

FLAT_UV = 0.5
"""A channel whose SD is below 0.5 µV carries no EEG (disconnected or flat)."""
FLAT_RATIO = 0.1
"""A channel under a tenth of the median channel's SD is flat for this recording."""
NOISY_RATIO = 3.0
"""A channel over three times the median channel's SD is noisy."""
NOISY_Z = 5.0
"""A channel whose SD is more than five robust spreads above the median is noisy."""
MAD_FLOOR = 0.1
"""The robust spread is at least this fraction of the median (see the module's text)."""
LINE_FREQS = (50.0, 60.0)
"""Mains frequencies looked for."""
LINE_EXCESS_DB = 12.0
"""How far (dB) a channel's mains peak must stand above the median channel's to be flagged."""
MAD_TO_SD = 1.4826
"""The MAD of a normal distribution times this is its standard deviation."""


def robust_z(values: Sequence[float], floor: float = 0.0) -> np.ndarray:
    """``(value - median) / (1.4826 * MAD)`` with the spread at least ``floor``; zeros when
    the spread is zero (every value the same)."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return v
    median = float(np.median(v))
    spread = max(MAD_TO_SD * float(np.median(np.abs(v - median))), float(floor))
    if spread <= 0:
        return np.zeros_like(v)
    return (v - median) / spread


def line_peak_db(data_uv: np.ndarray, sfreq: float) -> tuple[float | None, np.ndarray | None]:
    """``(mains frequency, per-channel peak in dB above its neighbours)``: for each of
    :data:`LINE_FREQS` under the Nyquist frequency (with 6 Hz to spare), the highest power
    within 1 Hz of it over the median power 2-6 Hz either side; the frequency whose peak is
    highest on some channel is returned. ``(None, None)`` when none can be measured
    (too low a sampling rate, or a recording shorter than 2 s)."""
    from scipy.signal import welch

    data = np.atleast_2d(np.asarray(data_uv, dtype=float))
    nperseg = int(min(data.shape[1], round(2 * sfreq)))  # 0.5 Hz resolution
    if nperseg < sfreq or data.shape[0] == 0:
        return None, None
    freqs, psd = welch(data, fs=sfreq, nperseg=nperseg, axis=-1)
    psd = np.maximum(psd, 1e-30)
    best: tuple[float | None, np.ndarray | None, float] = (None, None, -np.inf)
    for f0 in LINE_FREQS:
        if f0 + 6.0 >= sfreq / 2:
            continue
        peak = psd[:, np.abs(freqs - f0) <= 1.0].max(axis=1)
        near = (np.abs(freqs - f0) >= 2.0) & (np.abs(freqs - f0) <= 6.0)
        db = 10 * np.log10(peak / np.median(psd[:, near], axis=1))
        if float(db.max()) > best[2]:
            best = (f0, db, float(db.max()))
    return best[0], best[1]


def judge(
    names: Sequence[str],
    sd_uv: Sequence[float],
    line_db: Sequence[float] | None = None,
    line_freq: float | None = None,
    robust_uv: Sequence[float] | None = None,
) -> list[dict]:
    """Verdicts from the measures: one row per channel, ``channel``, ``std_uv``, ``ratio``
    (to the median channel's SD), ``z`` (robust z across channels of ``robust_uv``, each
    channel's robust SD over time, where given, so a few blinks do not make a frontal
    channel "noisy"; else of the SD), ``line_db`` (or None), ``verdict`` (``ok`` | ``flat``
    | ``noisy`` | ``line noise``) and ``reason`` (empty when ok)."""
    sd = np.asarray(sd_uv, dtype=float)
    if len(names) != sd.size:
        raise ValueError("one SD per channel name")
    median = float(np.median(sd)) if sd.size else 0.0
    spread_of = sd if robust_uv is None else np.asarray(robust_uv, dtype=float)
    z = robust_z(spread_of, floor=MAD_FLOOR * float(np.median(spread_of)) if sd.size else 0.0)
    line = None if line_db is None else np.asarray(line_db, dtype=float)
    if line is not None:
        line_median = float(np.median(line))
        line_spread = MAD_TO_SD * float(np.median(np.abs(line - line_median)))
        line_excess = line - line_median
    rows = []
    for i, name in enumerate(names):
        ratio = sd[i] / median if median > 0 else 1.0
        reasons: list[tuple[str, str]] = []
        if sd[i] < FLAT_UV:
            reasons.append(("flat", f"SD {sd[i]:.2f} µV, under {FLAT_UV} µV: no signal"))
        elif ratio < FLAT_RATIO:
            reasons.append(("flat", f"SD {ratio:.2f}× the median channel's ({median:.1f} µV)"))
        if ratio > NOISY_RATIO:
            reasons.append(("noisy", f"SD {ratio:.1f}× the median channel's ({median:.1f} µV)"))
        elif z[i] > NOISY_Z:
            reasons.append(
                ("noisy", f"amplitude {z[i]:.1f} robust spreads (MAD) above the median channel")
            )
        if (
            line is not None
            and line_excess[i] >= LINE_EXCESS_DB
            and line_excess[i] > 5 * line_spread
        ):
            reasons.append(
                (
                    "line noise",
                    f"{line_freq:g} Hz peak {line[i]:.0f} dB above its neighbours, "
                    f"{line_excess[i]:.0f} dB more than the median channel",
                )
            )
        rows.append(
            {
                "channel": str(name),
                "std_uv": round(float(sd[i]), 2),
                "ratio": round(float(ratio), 2),
                "z": round(float(z[i]), 1),
                "line_db": None if line is None else round(float(line[i]), 1),
                "verdict": reasons[0][0] if reasons else "ok",
                "reason": "; ".join(text for _, text in reasons),
            }
        )
    return rows


def channel_quality(data_uv: np.ndarray, names: Sequence[str], sfreq: float) -> dict:
    """Measure and judge ``data_uv`` (channels x samples, µV, already high-passed at 1 Hz).

    Returns ``{"rows": judge(...), "median_sd_uv", "line_freq", "median_line_db"}``."""
    data = np.atleast_2d(np.asarray(data_uv, dtype=float))
    if not len(names) or data.size == 0:
        return {"rows": [], "median_sd_uv": None, "line_freq": None, "median_line_db": None}
    sd = data.std(axis=1)
    robust = MAD_TO_SD * np.median(np.abs(data - np.median(data, axis=1, keepdims=True)), axis=1)
    line_freq, line_db = line_peak_db(data, sfreq)
    return {
        "rows": judge(names, sd, line_db, line_freq, robust),
        "median_sd_uv": round(float(np.median(sd)), 2) if sd.size else None,
        "line_freq": line_freq,
        "median_line_db": None if line_db is None else round(float(np.median(line_db)), 1),
    }
