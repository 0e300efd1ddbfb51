"""The canonical recording and the validation every reader applies.

A recording is an :class:`mne.io.Raw` in volts whose :class:`mne.Annotations` carry one
``sap/v1`` marker text per SAP (:mod:`eeg.markers`); other annotations (``BAD_...``,
``code/<n>`` for numeric events no table names) are kept beside them.
:func:`saps_from_raw` turns the markers back into SAPs with onsets.

Every reader ends in :func:`validate_raw`, which raises :class:`RecordingError` naming the
file and the problem: bad sampling rate, empty / duplicate / non-EEG channel names,
implausible units, NaN or infinite samples, SAP markers that do not parse, lie outside the
data, repeat (same episode and step, or the same marker twice at one time) or run backwards.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from eeg.markers import MarkerError, is_sap_marker, parse_marker
from games.sap import SAP

__all__ = ["RecordingError", "annotation_onsets", "saps_from_raw", "validate_raw"]

logger = logging.getLogger(__name__)

MAX_ABS_VOLTS = 0.5
"""Samples beyond +/- this many volts mean the units are wrong (e.g. µV read as V)."""


class RecordingError(ValueError):
    """A recording that cannot be used, with the file and the problem.

    Attributes
    ----------
    path : str
        The file (or ``"<memory>"``).
    problem : str
        What is wrong, in ErrP Lab's own words: safe to show to whoever sent the file (it
        quotes no third-party exception text and no other file's contents).
    detail : str
        What a third-party reader said, if one failed (for logs and the command line only:
        its text may hold paths or file contents).
    """

    def __init__(self, path: str | Path | None, problem: str, *, detail: str = ""):
        self.path = str(path) if path is not None else "<memory>"
        self.problem = problem
        self.detail = detail
        super().__init__(f"{self.path}: {problem}" + (f" ({detail})" if detail else ""))


def annotation_onsets(raw) -> np.ndarray:
    """Annotation onsets in seconds from the first sample of ``raw`` (``raw.times`` axis)."""
    # MNE stores annotation onsets including the raw's first_time (whether or not the
    # annotations have an orig_time), also after cropping
    return np.asarray(raw.annotations.onset, dtype=float) - raw.first_time


def saps_from_raw(raw, *, path: str | Path | None = None) -> list[SAP]:
    """The SAPs of a recording, from its ``sap/`` annotations, with onsets.

    Parameters
    ----------
    raw : mne.io.BaseRaw
    path : str or None
        Named in errors (default: the raw's file name).

    Returns
    -------
    saps : list of SAP
        In time order; ``onset`` is seconds from the first sample.

    Raises
    ------
    RecordingError
        If a ``sap/`` annotation does not parse.
    """
    path = path or _raw_path(raw)
    out = []
    for onset, desc in zip(annotation_onsets(raw), raw.annotations.description, strict=True):
        if not is_sap_marker(desc):
            continue
        try:
            out.append(parse_marker(desc, onset=float(onset)))
        except MarkerError as exc:
            raise RecordingError(path, f"bad SAP marker at {onset:.3f} s: {exc}") from None
    out.sort(key=lambda s: s.onset)
    return out


def _raw_path(raw) -> str:
    fn = getattr(raw, "filenames", None)
    if fn and fn[0]:
        return str(fn[0])
    return "<memory>"


def validate_raw(
    raw,
    path: str | Path | None = None,
    *,
    require_markers: bool = False,
    check_units: bool = True,
):
    """Check a recording and return it unchanged, or raise :class:`RecordingError`.

    Parameters
    ----------
    raw : mne.io.BaseRaw
    path : str or None
        Named in errors.
    require_markers : bool
        Fail when there is no SAP marker at all.
    check_units : bool
        Fail when an EEG sample exceeds :data:`MAX_ABS_VOLTS` (units are not volts).
    """
    import mne

    path = path or _raw_path(raw)
    sfreq = float(raw.info["sfreq"])
    if not np.isfinite(sfreq) or sfreq <= 0:
        raise RecordingError(path, f"invalid sampling rate {sfreq!r}")
    names = list(raw.ch_names)
    if any(not n.strip() for n in names):
        raise RecordingError(path, "a channel has an empty name")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise RecordingError(path, f"duplicate channel names: {', '.join(dup)}")
    eeg = mne.pick_types(raw.info, eeg=True, exclude=[])
    if len(eeg) == 0:
        raise RecordingError(path, "no EEG channel")
    if raw.n_times < 2:
        raise RecordingError(path, f"only {raw.n_times} sample(s) of data")
    data = raw.get_data(picks=eeg)
    bad = ~np.isfinite(data)
    if bad.any():
        ch, t = np.argwhere(bad)[0]
        raise RecordingError(
            path,
            f"{int(bad.sum())} NaN/infinite sample(s), first on {names[eeg[ch]]} at "
            f"{t / sfreq:.3f} s",
        )
    if check_units:
        peak = float(np.abs(data).max())
        if peak > MAX_ABS_VOLTS:
            raise RecordingError(
                path,
                f"EEG samples reach {peak:.3g} V; the channel units are not volts "
                "(declare the unit the file uses)",
            )
    saps = saps_from_raw(raw, path=path)
    if require_markers and not saps:
        raise RecordingError(path, "no SAP marker (sap/v1 ...) in the recording")
    duration = raw.n_times / sfreq
    outside = [s for s in saps if not (0.0 <= s.onset < duration)]
    if outside:
        s = outside[0]
        raise RecordingError(
            path,
            f"{len(outside)} SAP marker(s) outside the data (0-{duration:.3f} s), first "
            f"ep={s.episode} step={s.step} at {s.onset:.3f} s",
        )
    seen: dict[tuple, float] = {}
    for s in saps:
        key = (s.game, s.episode, s.step)
        if key in seen:
            raise RecordingError(
                path,
                f"duplicate SAP marker game={s.game} ep={s.episode} step={s.step} at "
                f"{seen[key]:.3f} s and {s.onset:.3f} s",
            )
        seen[key] = s.onset
    by_game: dict[str, list[SAP]] = {}
    for s in saps:
        by_game.setdefault(s.game, []).append(s)
    for game, items in by_game.items():
        order = [(s.episode, s.step) for s in items]  # items are in time order
        if order != sorted(order):
            i = next(i for i in range(1, len(order)) if order[i] < order[i - 1])
            raise RecordingError(
                path,
                f"{game} SAP markers out of order: ep={order[i][0]} step={order[i][1]} at "
                f"{items[i].onset:.3f} s comes after ep={order[i - 1][0]} step={order[i - 1][1]}",
            )
    return raw
