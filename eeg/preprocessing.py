"""Preprocessing of the paper: band-pass 0.5-40 Hz, epochs 0-0.8 s, 0.2 s pre-stimulus baseline.

One settings object (:class:`PreprocessingSettings`) drives both the offline path (filter the
continuous recording, then cut epochs at the SAP markers: :func:`epochs_from_raw`) and the
online path (filter a short raw window around one SAP, then cut: :func:`epoch_window`), so
that a decoder trained offline sees the same kind of epoch on a rig and from
:meth:`eeg.simulate.SimulatedSubject.epoch_for`.

The filter is a zero-phase Butterworth band-pass (second-order sections, applied forward
and backward with :func:`scipy.signal.sosfiltfilt`), i.e. what ``raw.filter(method='iir')``
does in MNE, implemented here so the offline and online paths share one filter exactly.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from games.sap import SAP

__all__ = [
    "EpochSet",
    "PreprocessingError",
    "PreprocessingSettings",
    "bandpass_sos",
    "epoch_array",
    "epoch_window",
    "epochs_from_events",
    "epochs_from_raw",
    "filter_data",
    "labels_from_saps",
]

logger = logging.getLogger(__name__)


class PreprocessingError(ValueError):
    """Settings that cannot apply to the data (e.g. a band edge above Nyquist)."""


@dataclass(frozen=True)
class PreprocessingSettings:
    """Every preprocessing parameter, in one place (defaults: the paper's).

    Attributes
    ----------
    l_freq : float
        High-pass edge, Hz (paper: 0.5).
    h_freq : float
        Low-pass edge, Hz (paper: 40).
    filter_order : int
        Butterworth order of the band-pass design; applied forward and backward (zero phase,
        effective order doubled).
    tmin, tmax : float
        The decoder's window relative to the SAP onset, seconds (paper: 0 to 0.8 s). Both
        ends inclusive, as in MNE.
    baseline : tuple of float or None
        Interval (s, relative to onset) whose per-channel mean is subtracted (paper: the
        0.2 s before the action).
    reject_peak_to_peak : float or None
        Optional artefact rejection: epochs whose peak-to-peak amplitude on any channel
        (after filtering, within ``tmin..tmax``) exceeds this many volts are rejected (and
        reported in :attr:`EpochSet.dropped`). None (default) keeps all, as the paper did.
    online_pad : float
        Seconds of raw signal before ``min(tmin, baseline)`` and after ``tmax`` that the
        online path filters along with the window, so that the filter's edge transients
        fall outside it.
    """

    l_freq: float = 0.5
    h_freq: float = 40.0
    filter_order: int = 4
    tmin: float = 0.0
    tmax: float = 0.8
    baseline: tuple[float, float] | None = (-0.2, 0.0)
    reject_peak_to_peak: float | None = None
    online_pad: float = 3.0

    def __post_init__(self) -> None:
        for name in ("l_freq", "h_freq", "tmin", "tmax", "online_pad"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PreprocessingError(f"{name} must be a number, got {value!r}")
            if not np.isfinite(value):
                raise PreprocessingError(f"{name} must be finite, got {value!r}")
        if (
            isinstance(self.filter_order, bool)
            or not isinstance(self.filter_order, int)
            or not 1 <= self.filter_order <= 10
        ):
            raise PreprocessingError(
                f"filter_order must be an integer 1-10, got {self.filter_order!r}"
            )
        if self.reject_peak_to_peak is not None and not (
            isinstance(self.reject_peak_to_peak, (int, float)) and self.reject_peak_to_peak > 0
        ):
            raise PreprocessingError(
                f"reject_peak_to_peak must be > 0 volts or None, got {self.reject_peak_to_peak!r}"
            )
        if not 0 < self.l_freq < self.h_freq:
            raise PreprocessingError(f"need 0 < l_freq < h_freq, got {self.l_freq}, {self.h_freq}")
        if self.tmax <= self.tmin:
            raise PreprocessingError(f"need tmin < tmax, got {self.tmin}, {self.tmax}")
        if self.baseline is not None:
            try:
                b0, b1 = (float(v) for v in self.baseline)
            except (TypeError, ValueError):
                raise PreprocessingError(
                    f"baseline must be (start, end) in seconds or None, got {self.baseline!r}"
                ) from None
            if not (np.isfinite(b0) and np.isfinite(b1)) or b1 <= b0:
                raise PreprocessingError(f"baseline must be (start, end), got {self.baseline}")
            object.__setattr__(self, "baseline", (float(b0), float(b1)))

    @property
    def window_start(self) -> float:
        """Earliest time (s, relative to onset) the epoch needs: baseline or tmin."""
        return min(self.tmin, self.baseline[0]) if self.baseline else self.tmin

    def to_dict(self) -> dict:
        d = asdict(self)
        d["baseline"] = list(self.baseline) if self.baseline else None
        return d

    @classmethod
    def from_dict(cls, data: dict) -> PreprocessingSettings:
        from dataclasses import fields

        data = dict(data)
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise PreprocessingError(
                f"unknown preprocessing setting(s): {', '.join(sorted(unknown))}"
            )
        if data.get("baseline") is not None:
            data["baseline"] = tuple(data["baseline"])
        return cls(**data)


@lru_cache(maxsize=32)
def bandpass_sos(sfreq: float, l_freq: float, h_freq: float, order: int) -> np.ndarray:
    """Butterworth band-pass in second-order sections, shape (n_sections, 6)."""
    from scipy.signal import butter

    nyq = sfreq / 2.0
    if h_freq >= nyq:
        raise PreprocessingError(
            f"low-pass edge {h_freq} Hz must be below Nyquist ({nyq} Hz at {sfreq} Hz sampling)"
        )
    return butter(order, [l_freq, h_freq], btype="bandpass", fs=sfreq, output="sos")


@lru_cache(maxsize=32)
def _zi_and_padlen(
    sfreq: float, l_freq: float, h_freq: float, order: int
) -> tuple[np.ndarray, int]:
    from scipy.signal import sosfilt_zi

    sos = bandpass_sos(sfreq, l_freq, h_freq, order)
    zeros = min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return sosfilt_zi(sos), 3 * (2 * len(sos) + 1 - zeros)


def filter_data(data: np.ndarray, sfreq: float, settings: PreprocessingSettings) -> np.ndarray:
    """Zero-phase band-pass along the last axis.

    The same numbers as ``scipy.signal.sosfiltfilt(sos, data)`` (odd extension, default pad
    length; tested), with the initial conditions cached so that filtering one short online
    window costs about half as much.

    Parameters
    ----------
    data : ndarray, shape (..., n_times)
        Volts.
    sfreq : float
        Hz.
    settings : PreprocessingSettings

    Returns
    -------
    filtered : ndarray, same shape, float64
    """
    from scipy.signal import sosfilt

    key = (float(sfreq), settings.l_freq, settings.h_freq, settings.filter_order)
    sos = bandpass_sos(*key)
    zi, padlen = _zi_and_padlen(*key)
    x = np.asarray(data, dtype=float)
    if x.shape[-1] <= padlen:
        raise PreprocessingError(
            f"{x.shape[-1]} samples are too few to band-pass (need more than {padlen})"
        )
    # odd extension at both ends
    left = 2 * x[..., :1] - x[..., padlen:0:-1]
    right = 2 * x[..., -1:] - x[..., -2 : -padlen - 2 : -1]
    ext = np.concatenate([left, x, right], axis=-1)
    shape = (zi.shape[0],) + (1,) * (x.ndim - 1) + (2,)
    zi_b = zi.reshape(shape)
    y, _ = sosfilt(sos, ext, axis=-1, zi=zi_b * ext[..., :1][None])
    y = y[..., ::-1]
    y, _ = sosfilt(sos, y, axis=-1, zi=zi_b * y[..., :1][None])
    return np.ascontiguousarray(y[..., ::-1][..., padlen:-padlen])


def epoch_array(
    filtered: np.ndarray,
    sfreq: float,
    onset_samples: np.ndarray,
    settings: PreprocessingSettings,
) -> np.ndarray:
    """Cut baseline-corrected epochs out of filtered continuous data.

    Parameters
    ----------
    filtered : ndarray, shape (n_channels, n_samples)
        Band-passed data, volts.
    sfreq : float
    onset_samples : ndarray of int, shape (n_epochs,)
        Sample index of each onset; every window must lie inside the data.
    settings : PreprocessingSettings

    Returns
    -------
    X : ndarray, shape (n_epochs, n_channels, n_times)
        ``n_times = round(tmax*sfreq) - round(tmin*sfreq) + 1``.
    """
    onset_samples = np.asarray(onset_samples, dtype=int)
    i_tmin = int(round(settings.tmin * sfreq))
    i_tmax = int(round(settings.tmax * sfreq))
    idx = onset_samples[:, None] + np.arange(i_tmin, i_tmax + 1)[None, :]
    X = filtered[:, idx].transpose(1, 0, 2)  # (n_epochs, n_channels, n_times)
    if settings.baseline is not None:
        b0 = int(round(settings.baseline[0] * sfreq))
        b1 = int(round(settings.baseline[1] * sfreq))
        bidx = onset_samples[:, None] + np.arange(b0, b1 + 1)[None, :]
        base = filtered[:, bidx].mean(axis=2).T  # (n_epochs, n_channels)
        X = X - base[:, :, None]
    return np.ascontiguousarray(X)


def epoch_window(
    window: np.ndarray, sfreq: float, onset_index: int, settings: PreprocessingSettings
) -> np.ndarray:
    """The online path: filter one raw window and cut the epoch of the SAP it holds.

    Parameters
    ----------
    window : ndarray, shape (n_channels, n_samples)
        Raw volts, ideally from ``onset - settings.online_pad + window_start`` to
        ``onset + tmax + settings.online_pad``.
    sfreq : float
    onset_index : int
        Sample of the SAP onset inside ``window``.
    settings : PreprocessingSettings

    Returns
    -------
    epoch : ndarray, shape (n_channels, n_times)
    """
    filtered = filter_data(window, sfreq, settings)
    return epoch_array(filtered, sfreq, np.array([onset_index]), settings)[0]


def labels_from_saps(saps: list[SAP]) -> np.ndarray:
    """Oracle ErrP labels: 1 = error (commission/omission), 0 = correct, -1 = unknown."""
    return np.array([(-1 if s.outcome == "unknown" else int(s.is_error)) for s in saps], dtype=int)


def sap_table(saps):
    """The SAP fields, one row per SAP, as a :class:`pandas.DataFrame` (the one home of these
    columns: :meth:`EpochSet.metadata` and the BIDS ``events.tsv`` of :mod:`eeg.bids`).

    Columns: ``game``, ``episode``, ``step``, ``state``, ``action``, ``next_state`` (states
    as ``"r:c"`` text, so they compare and group like values) and ``outcome``.
    """
    import pandas as pd

    def text(state) -> str:
        return ":".join(str(int(v)) for v in state)

    return pd.DataFrame(
        {
            "game": [s.game for s in saps],
            "episode": [int(s.episode) for s in saps],
            "step": [int(s.step) for s in saps],
            "state": [text(s.state) for s in saps],
            "action": [int(s.action) for s in saps],
            "next_state": [text(s.next_state) for s in saps],
            "outcome": [s.outcome for s in saps],
        }
    )


@dataclass
class EpochSet:
    """Epochs of one recording, ready for the decoder.

    Attributes
    ----------
    X : ndarray, shape (n_epochs, n_channels, n_times)
        Volts, filtered and baseline-corrected.
    y : ndarray of int, shape (n_epochs,)
        Oracle labels (1 error, 0 correct, -1 unknown outcome).
    saps : list of SAP
        One per epoch, with onsets (s from the start of the recording).
    times : ndarray, shape (n_times,)
        Seconds relative to the onset.
    ch_names : list of str
    sfreq : float
    dropped : list of (SAP or Event, str)
        SAPs (events) without an epoch, and why (window outside the data, artefact).
    source : str
        Where the epochs came from (file name or "memory").
    events : list of eeg.events.Event or None
        For a recording of a task that is not one of the games (its own events, labelled by
        an :class:`eeg.events.EventMapping`): one per epoch, and ``saps`` is empty. None for
        ErrP Lab's SAP-marked recordings.
    task : str or None
        The task of such epochs (``"oddball"``); None for SAP epochs (their game is in each
        SAP).
    """

    X: np.ndarray
    y: np.ndarray
    saps: list[SAP]
    times: np.ndarray
    ch_names: list[str]
    sfreq: float
    dropped: list[tuple[SAP, str]] = field(default_factory=list)
    source: str = "memory"
    events: list | None = None
    task: str | None = None

    def __len__(self) -> int:
        return len(self.y)

    @property
    def tasks(self) -> list[str]:
        """The games (SAP epochs) or the task (event epochs) these epochs come from, sorted."""
        if self.events is not None:
            return [self.task or "custom"]
        return sorted({s.game for s in self.saps})

    @property
    def onsets(self) -> np.ndarray:
        """Onset of each epoch, s from the start of its recording (NaN when unknown)."""
        items = self.events if self.events is not None else self.saps
        return np.array([np.nan if e.onset is None else float(e.onset) for e in items])

    EVENT_CODES = {"correct": 1, "commission": 2, "omission": 3, "unknown": 4}
    """Stable MNE event code of each outcome (the same in every file, as in BIDS ``value``)."""

    def metadata(self):
        """One row per epoch: :func:`sap_table` of the SAPs, then ``error`` (the oracle label:
        1 wrong, 0 correct, -1 unknown) and ``onset`` (s), as a :class:`pandas.DataFrame`."""
        if self.events is not None:
            import pandas as pd

            return pd.DataFrame(
                {
                    "task": [self.task or "custom"] * len(self.events),
                    "event": [e.description for e in self.events],
                    "error": np.asarray(self.y, dtype=int),
                    "onset": [float(e.onset) for e in self.events],
                }
            )
        table = sap_table(self.saps)
        table["error"] = np.asarray(self.y, dtype=int)
        table["onset"] = [np.nan if s.onset is None else float(s.onset) for s in self.saps]
        return table

    def to_mne(self):
        """These epochs as an :class:`mne.EpochsArray`, the SAP fields as its ``metadata``.

        So MNE's tools apply as they are: ``epochs["outcome == 'commission'"]``,
        ``epochs["error == 1"].average().plot()``, ``mne.stats`` on ``epochs.get_data()``.
        The event id of each epoch is its outcome (:attr:`EVENT_CODES`), the event sample its
        onset (or the epoch index when the onset is unknown), ``tmin`` the first time of
        :attr:`times`. Data stay in volts, channels typed ``eeg``.

        Returns
        -------
        epochs : mne.EpochsArray, shape (n_epochs, n_channels, n_times)
        """
        import mne

        info = mne.create_info(list(self.ch_names), float(self.sfreq), ch_types="eeg")
        onsets = self.onsets
        samples = np.where(
            np.isnan(onsets), np.arange(len(onsets)), np.round(np.nan_to_num(onsets) * self.sfreq)
        ).astype(np.int64)
        if len(np.unique(samples)) != len(samples):  # MNE needs distinct event samples
            samples = np.arange(len(self), dtype=np.int64)
        if self.events is not None:
            table = {"correct": 1, "error": 2}
            codes = np.where(np.asarray(self.y) == 1, 2, 1).astype(int)
        else:
            table = self.EVENT_CODES
            codes = np.asarray([table.get(s.outcome, 4) for s in self.saps], dtype=int)
        events = np.column_stack([samples, np.zeros_like(samples), codes])
        present = {name: code for name, code in table.items() if code in codes}
        return mne.EpochsArray(
            np.asarray(self.X, dtype=float),
            info,
            events=events,
            tmin=float(self.times[0]),
            event_id=present or None,
            metadata=self.metadata(),
            verbose="error",
        )

    def subset(self, mask: np.ndarray) -> EpochSet:
        """The epochs where ``mask`` is true (bool array or indices)."""
        idx = np.flatnonzero(mask) if np.asarray(mask).dtype == bool else np.asarray(mask)
        return EpochSet(
            self.X[idx], self.y[idx], [self.saps[i] for i in idx] if self.saps else [],
            self.times, self.ch_names, self.sfreq, list(self.dropped), self.source,
            None if self.events is None else [self.events[i] for i in idx], self.task,
        )  # fmt: skip


class EpochSetMismatch(PreprocessingError):
    """Epoch sets that cannot be pooled: other channels, sampling rate or window.

    Attributes
    ----------
    first, other : EpochSet
        The first set and the one that differs from it.
    """

    def __init__(self, first: EpochSet, other: EpochSet) -> None:
        super().__init__(
            f"{other.source}: channels / sampling rate / window differ from {first.source}"
        )
        self.first, self.other = first, other


def pool_epoch_sets(epoch_sets) -> EpochSet:
    """The epochs of several recordings as one set (a subject's sessions of one task, the
    training files of ``errp decode``), in the order given.

    Parameters
    ----------
    epoch_sets : sequence of EpochSet, at least one
        Of the same channels (names and order), sampling rate and window (``n_times``).

    Returns
    -------
    EpochSet
        ``X`` of shape (sum of n_epochs, n_channels, n_times), the SAPs (or events), dropped
        SAPs and sources of every set; ``events`` / ``task`` only when every set has events.

    Raises
    ------
    EpochSetMismatch
        When a set differs from the first in channels, sampling rate or window.
    """
    sets = list(epoch_sets)
    if not sets:
        raise ValueError("pool_epoch_sets needs at least one epoch set")
    first = sets[0]
    for other in sets[1:]:
        if (
            other.ch_names != first.ch_names
            or other.sfreq != first.sfreq
            or other.X.shape[2] != first.X.shape[2]
        ):
            raise EpochSetMismatch(first, other)
    if len(sets) == 1:
        return first
    with_events = all(e.events is not None for e in sets)
    return EpochSet(
        np.concatenate([e.X for e in sets]),
        np.concatenate([e.y for e in sets]),
        [sap for e in sets for sap in e.saps],
        first.times,
        first.ch_names,
        first.sfreq,
        [d for e in sets for d in e.dropped],
        ",".join(e.source for e in sets),
        [event for e in sets for event in e.events] if with_events else None,
        "+".join(sorted({t for e in sets for t in e.tasks})) if with_events else None,
    )


def epochs_from_raw(
    raw, settings: PreprocessingSettings | None = None, *, picks: str | list[str] = "eeg"
) -> EpochSet:
    """Band-pass a recording and cut one epoch per SAP marker.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        The canonical recording (volts, SAP annotations).
    settings : PreprocessingSettings or None
        Default: the paper's.
    picks : str or list of str
        Channels passed to :meth:`mne.io.Raw.get_data` (default all EEG channels).

    Returns
    -------
    epochs : EpochSet
        SAPs whose window is not inside the data, or that the optional artefact rejection
        rejects, are listed in ``dropped`` (and logged), not silently lost.
    """
    from eeg.io.base import saps_from_raw

    settings = settings or PreprocessingSettings()
    saps = saps_from_raw(raw)
    X, kept, dropped, times, ch_names, sfreq, source = _cut(
        raw, saps, [s.onset for s in saps], settings, picks, what="SAPs"
    )
    return EpochSet(X, labels_from_saps(kept), kept, times, ch_names, sfreq, dropped, source)


def epochs_from_events(
    raw,
    mapping,
    settings: PreprocessingSettings | None = None,
    *,
    picks: str | list[str] = "eeg",
    task: str | None = None,
    source: str | None = None,
) -> EpochSet:
    """Band-pass a recording and cut one epoch per event the mapping labels.

    For recordings of a task that is not one of ErrP Lab's games: their own events (any
    annotation or stim-channel code, :func:`eeg.events.file_events`) are labelled 1 (error)
    or 0 (correct) by ``mapping``; events neither class names are ignored.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        Volts.
    mapping : eeg.events.EventMapping
    settings : PreprocessingSettings or None
        Default: the paper's.
    picks : str or list of str
        ``"eeg"`` (all EEG channels) or channel names.
    task : str or None
        The task name stored with the epochs (default: from the file name, see
        :func:`eeg.events.task_from_filename`).
    source : str or None
        The file to name in errors and in ``EpochSet.source`` (default: the raw's first
        file; for BrainVision that is the ``.eeg`` data file, so pass the ``.vhdr``).

    Returns
    -------
    epochs : EpochSet
        ``events`` one per epoch, ``saps`` empty, ``y`` the mapped labels.

    Raises
    ------
    RecordingError
        A code of the mapping matches no event (the message lists the file's events with
        counts), an event matches both classes, or a class has no epoch (e.g. all its
        events lie too close to the ends of the data for the window).
    """
    from eeg.events import check_task, file_events, task_from_filename
    from eeg.io.base import RecordingError

    settings = settings or PreprocessingSettings()
    path = source or _source(raw)
    events = mapping.label_events(file_events(raw), path=path)
    task = check_task(task) if task is not None else task_from_filename(path)
    X, kept, dropped, times, ch_names, sfreq, _ = _cut(
        raw, events, [e.onset for e in events], settings, picks, what="events"
    )
    y = np.array([e.label for e in kept], dtype=int)
    for label, name, patterns in ((1, "error", mapping.error), (0, "correct", mapping.correct)):
        n_events = sum(e.label == label for e in events)
        if not (y == label).any():
            why = (
                f"its {n_events} event(s) have no complete epoch (window {settings.window_start:g}"
                f" to {settings.tmax:g} s inside the data{', artefact rejection' if settings.reject_peak_to_peak else ''})"
                if n_events
                else "no event"
            )
            raise RecordingError(
                path, f"the {name} class ({', '.join(map(repr, patterns))}) has no epochs: {why}"
            )
    return EpochSet(X, y, [], times, ch_names, sfreq, dropped, path, kept, task)


def _source(raw) -> str:
    fn = getattr(raw, "filenames", None)
    return str(fn[0]) if fn and fn[0] else "memory"


def _cut(raw, items, onsets_s, settings: PreprocessingSettings, picks, *, what: str):
    """Filter the picked channels of ``raw`` and cut an epoch at each onset (s).

    Returns ``X, kept items, dropped (item, reason), times, ch_names, sfreq, source``.
    """
    sfreq = float(raw.info["sfreq"])
    idx = _pick_indices(raw, picks)
    data = raw.get_data(picks=idx)
    ch_names = [raw.ch_names[i] for i in idx]
    filtered = filter_data(data, sfreq, settings)
    onsets = np.array([int(round(o * sfreq)) for o in onsets_s], dtype=int)
    i_start = int(round(settings.window_start * sfreq))
    i_end = int(round(settings.tmax * sfreq))
    n = filtered.shape[1]
    inside = (onsets + i_start >= 0) & (onsets + i_end < n)
    dropped = [
        (s, "epoch window outside the data") for s, ok in zip(items, inside, strict=True) if not ok
    ]
    keep = np.flatnonzero(inside)
    X = epoch_array(filtered, sfreq, onsets[keep], settings)
    kept = [items[i] for i in keep]
    if settings.reject_peak_to_peak is not None and len(kept):
        ptp = X.max(axis=2) - X.min(axis=2)
        good = (ptp <= settings.reject_peak_to_peak).all(axis=1)
        dropped += [
            (s, "peak-to-peak above threshold") for s, g in zip(kept, good, strict=True) if not g
        ]
        X = X[good]
        kept = [s for s, g in zip(kept, good, strict=True) if g]
    source = _source(raw)
    if dropped:
        logger.warning("%s: %d of %d %s have no epoch (%s)", source, len(dropped), len(items),
                       what, "; ".join(sorted({r for _, r in dropped})))  # fmt: skip
    i_tmin = int(round(settings.tmin * sfreq))
    times = np.arange(i_tmin, int(round(settings.tmax * sfreq)) + 1) / sfreq
    return X, kept, dropped, times, ch_names, sfreq, source


def _pick_indices(raw, picks) -> list[int]:
    import mne

    if isinstance(picks, str):
        if picks != "eeg":
            raise PreprocessingError(
                f"picks must be 'eeg' or a list of channel names, got {picks!r}"
            )
        idx = list(mne.pick_types(raw.info, eeg=True, exclude=[]))
        if not idx:
            raise PreprocessingError("the recording has no EEG channel")
        return idx
    missing = [p for p in picks if p not in raw.ch_names]
    if missing:
        raise PreprocessingError(
            f"channels not in the recording: {', '.join(missing)} (it has "
            f"{', '.join(raw.ch_names)})"
        )
    if len(set(picks)) != len(picks):
        raise PreprocessingError(f"channels given twice: {', '.join(picks)}")
    return [raw.ch_names.index(p) for p in picks]
