"""Continuous, crash-safe recording of a rig session, and the final file with SAP annotations.

While a session runs, :class:`SessionRecorder` appends the EEG and the markers to an OpenViBE
CSV (``<out>.openvibe.csv``, the layout of OpenViBE's "CSV File Writer", µV) beside a side-car
code table (``<out>.openvibe.markers.json``) every ``flush_interval`` seconds:

- each flush is one ``write`` system call of whole lines followed by ``fsync``, so a killed
  process leaves a file that ends on a complete line; the side-car is replaced atomically
  (write + ``fsync`` + rename) *before* any line carrying a new code is written;
- samples are written once they are ``safety`` seconds old, so that the marker of a frame
  shown at time *t* is known before the samples around *t* are written; a crash loses at
  most ``flush_interval + safety`` seconds (1.25 s by default) plus what the source had not
  yet delivered;
- the partial file is a valid recording: :func:`eeg.io.read_recording` reads it (and the
  platform accepts it) with every SAP that had been shown up to then.

Onsets: every timestamp is on :func:`rig.lsl.local_clock`. A marker's place in the data is
found on the sample clock ``t_i = a + b i`` fitted by least squares to the samples within
2 s of it (:func:`local_position`; pyxdf de-jitters LabRecorder files the same way, per
segment), so jitter in the arrival times of samples (BrainFlow stamps samples when they are
read from the dongle) does not move markers, and a source whose rate wanders (BrainFlow's
synthetic board on a loaded machine) or that stalled and caught up bends the clock only
locally. A constant transport delay (amplifier to PC) is not in any timestamp and is not
corrected. The global fit (:class:`SampleClock`) is logged at the end.

:meth:`SessionRecorder.close` writes the final file (FIF by default; EDF+ or BrainVision by
the extension of ``out``) with one annotation per SAP: the marker text at its onset
(seconds from the first sample), duration 0.
"""

from __future__ import annotations

import logging
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eeg.io.openvibe_csv import header_fields
from eeg.io.suffixes import MARKER_SIDECARS
from eeg.markers import MarkerTable
from games.sap import SAP
from rig.errors import RigError
from rig.markers_out import MarkerCodebook

__all__ = ["RecordedMarker", "SampleClock", "SessionRecorder", "continuous_paths"]

logger = logging.getLogger(__name__)


def continuous_paths(out: str | Path) -> tuple[Path, Path]:
    """``(csv, side-car)`` of the continuous file written beside the final file ``out``."""
    out = Path(out)
    stem = out.name
    for suffix in ("_raw.fif", ".fif", ".edf", ".vhdr", ".bdf"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
            break
    csv = out.with_name(f"{stem}.openvibe.csv")
    return csv, csv.with_name(f"{stem}.openvibe{MARKER_SIDECARS[0]}")


@dataclass(frozen=True)
class RecordedMarker:
    """A marker as the recorder holds it."""

    sap: SAP
    text: str
    code: int
    timestamp: float
    """Onset on :func:`rig.lsl.local_clock`, s."""


class SampleClock:
    """Online least-squares fit of sample timestamps: ``t_i = a + b i`` (Welford updates).

    ``b`` is the measured sample period (1/sfreq of the amplifier's crystal, seen through the
    host clock) and ``a`` the time of sample 0, both free of arrival jitter.
    """

    def __init__(self, sfreq: float) -> None:
        self.nominal = 1.0 / float(sfreq)
        self.n = 0
        self._t0: float | None = None
        self._mi = self._mt = self._cit = self._cii = 0.0

    def update(self, timestamps: np.ndarray) -> None:
        """Add the timestamps of the next samples (in order)."""
        ts = np.asarray(timestamps, dtype=float)
        if ts.size == 0:
            return
        if self._t0 is None:
            self._t0 = float(ts[0])
        idx = np.arange(self.n, self.n + ts.size, dtype=float)
        t = ts - self._t0
        # merge the chunk's statistics into the running ones (Chan et al.)
        m = ts.size
        mi, mt = idx.mean(), t.mean()
        cit = float(((idx - mi) * (t - mt)).sum())
        cii = float(((idx - mi) ** 2).sum())
        n = self.n
        total = n + m
        di, dt = mi - self._mi, mt - self._mt
        self._cit += cit + di * dt * n * m / total
        self._cii += cii + di * di * n * m / total
        self._mi += di * m / total
        self._mt += dt * m / total
        self.n = total

    @property
    def period(self) -> float:
        """Fitted seconds per sample (the nominal period until 2 s of data are in)."""
        if self.n * self.nominal < 2.0 or self._cii <= 0:
            return self.nominal
        return self._cit / self._cii

    @property
    def origin(self) -> float:
        """Fitted time of sample 0 (local clock, s)."""
        if self._t0 is None:
            raise RigError("no sample recorded yet")
        return self._t0 + self._mt - self.period * self._mi

    def position(self, t: float) -> float:
        """Fractional sample index of time ``t`` (local clock, s)."""
        return (float(t) - self.origin) / self.period


def local_position(stamps: np.ndarray, t: float, *, window: float = 2.0) -> float:
    """Fractional sample index of time ``t`` on the sample clock fitted around it.

    A least-squares line ``t_i = a + b i`` through the samples stamped within ``window``
    seconds of ``t`` (all samples when fewer than 2 s of them are there): arrival jitter
    averages out, while a rate that drifts or a gap (a source that stalled and caught up)
    only bends the clock locally.

    Parameters
    ----------
    stamps : ndarray, shape (n_samples,)
        Sample timestamps, non-decreasing (local clock, s).
    t : float
        The time to place (local clock, s).
    window : float
        Half-width of the fitted stretch, s.
    """
    n = stamps.size
    if n == 0:
        raise RigError("no sample recorded yet")
    if n == 1:
        return 0.0
    lo = int(np.searchsorted(stamps, t - window, side="left"))
    hi = int(np.searchsorted(stamps, t + window, side="right"))
    if hi - lo < 2 or stamps[hi - 1] - stamps[lo] < min(2.0, window):
        lo, hi = max(0, min(lo, n - 2)), n
        if stamps[hi - 1] - stamps[lo] < min(2.0, window):
            lo = 0
    idx = np.arange(lo, hi, dtype=float)
    ts = stamps[lo:hi]
    mi, mt = idx.mean(), ts.mean()
    cii = float(((idx - mi) ** 2).sum())
    if cii <= 0 or not np.isfinite(cii):
        return float(lo)
    b = float(((idx - mi) * (ts - mt)).sum()) / cii
    if b <= 0:
        return float(np.interp(t, stamps, np.arange(n)))
    return mi + (t - mt) / b


class SessionRecorder:
    """Records one session: EEG chunks and markers, to disk as they come, and a final file.

    Parameters
    ----------
    out : str or Path
        The final file (``.fif`` / ``_raw.fif``, ``.edf`` or ``.vhdr``). The continuous CSV and
        its side-car go beside it (:func:`continuous_paths`).
    ch_names : list of str
        EEG channel labels.
    sfreq : float
        Nominal sampling rate, Hz.
    codebook : MarkerCodebook or None
        Marker codes (shared with the sinks so that every channel carries the same code).
    flush_interval : float
        Seconds between two writes to the continuous file.
    safety : float
        Samples younger than this are written at the next flush (room for late markers).
    overwrite : bool
        Replace existing files (default: refuse, before the session starts).
    description : str
        Written into the final file's ``info["description"]``.
    """

    def __init__(
        self,
        out: str | Path,
        ch_names: list[str],
        sfreq: float,
        *,
        codebook: MarkerCodebook | None = None,
        flush_interval: float = 1.0,
        safety: float = 0.25,
        overwrite: bool = False,
        description: str = "",
    ) -> None:
        self.out = Path(out)
        if self.out.suffix.lower() not in (".fif", ".edf", ".vhdr"):
            raise RigError(f"{self.out}: the recording must end in .fif, .edf or .vhdr")
        self.csv_path, self.table_path = continuous_paths(self.out)
        for path in (self.out, self.csv_path, self.table_path):
            if path.exists() and not overwrite:
                raise RigError(f"{path} exists (choose another --out, or --overwrite)")
        if not self.out.parent.is_dir():
            raise RigError(f"folder {self.out.parent} does not exist")
        self.ch_names = list(ch_names)
        self.sfreq = float(sfreq)
        self.codebook = codebook if codebook is not None else MarkerCodebook()
        self.flush_interval = float(flush_interval)
        self.safety = float(safety)
        self.description = description
        self.clock = SampleClock(self.sfreq)
        self.markers: list[RecordedMarker] = []
        self._chunks: list[np.ndarray] = []
        self._stamps: list[np.ndarray] = []
        self._pend: list[np.ndarray] = [np.zeros((len(self.ch_names), 0))]  # not yet on disk
        self._pend_ts: list[np.ndarray] = [np.zeros(0)]
        self._n = 0  # samples received
        self._written = 0  # samples written to the CSV
        self._marker_written = 0  # markers written to the CSV
        self._table_size = 0
        self.table_paths: list[Path] = [self.table_path]
        """Side-cars rewritten whenever a new code appears (e.g. beside BrainFlow's own file)."""
        self._last_flush: float | None = None
        self._lock = threading.RLock()
        self._fd: int | None = None
        self.closed = False

    # ---------------------------------------------------------------- input
    def open(self) -> None:
        """Create the continuous file (header line)."""
        header = ",".join(header_fields(self.sfreq, self.ch_names)) + "\n"
        flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_BINARY", 0)
        self._fd = os.open(self.csv_path, flags, 0o644)
        os.write(self._fd, header.encode())
        os.fsync(self._fd)
        self.codebook.write(self.table_path)

    def add_chunk(self, data: np.ndarray, timestamps: np.ndarray) -> None:
        """Append samples: ``data`` (n_channels, n) volts, ``timestamps`` (n,) local clock."""
        if timestamps.size == 0:
            return
        if data.shape != (len(self.ch_names), timestamps.size):
            raise RigError(
                f"chunk of shape {data.shape} for {len(self.ch_names)} channels and "
                f"{timestamps.size} timestamps"
            )
        with self._lock:
            chunk, stamps = np.array(data, dtype=float), np.array(timestamps, dtype=float)
            self._chunks.append(chunk)
            self._stamps.append(stamps)
            self._pend.append(chunk)
            self._pend_ts.append(stamps)
            self._n += timestamps.size
            self.clock.update(timestamps)

    def add_marker(self, sap: SAP, text: str, timestamp: float) -> int:
        """Record a marker; returns its code."""
        code = self.codebook.code_for(text)
        with self._lock:
            self.markers.append(RecordedMarker(sap, text, code, float(timestamp)))
        return code

    @property
    def n_samples(self) -> int:
        return self._n

    def last_timestamp(self) -> float | None:
        """Timestamp of the newest sample received, or None."""
        with self._lock:
            return float(self._stamps[-1][-1]) if self._stamps else None

    # ---------------------------------------------------------------- continuous file
    def maybe_flush(self, now: float) -> None:
        """Flush if ``flush_interval`` has passed since the last flush."""
        if self._last_flush is None or now - self._last_flush >= self.flush_interval:
            self.flush(now)

    def flush(self, now: float | None = None, *, final: bool = False) -> None:
        """Write the samples older than ``now - safety`` (all with ``final``) and the markers
        that fall among them (or before them) to the continuous file."""
        if self._fd is None:
            return
        with self._lock:
            self._last_flush = now
            if self._n == self._written and len(self.markers) == self._marker_written:
                return
            pend = np.concatenate(self._pend, axis=1) if len(self._pend) > 1 else self._pend[0]
            pend_ts = np.concatenate(self._pend_ts) if len(self._pend_ts) > 1 else self._pend_ts[0]
            if final or now is None:
                upto = self._n
            else:
                upto = self._written + int(
                    np.searchsorted(pend_ts, now - self.safety, side="right")
                )
            new_markers = self.markers[self._marker_written :]
            if new_markers:
                all_ts = self._all_stamps()
                pending = [(local_position(all_ts, m.timestamp), m) for m in new_markers]
            else:
                pending = []
            due = [(p, m) for p, m in pending if final or p < upto - 0.5]
            markers = sorted(due, key=lambda pm: pm[0])
            self._marker_written += len(due)
            size = len(self.codebook)
            if size != self._table_size:
                for table_path in self.table_paths:  # codes on disk before lines that use them
                    self.codebook.write(table_path)
                self._table_size = size
            lines = []
            by_row: dict[int, list[tuple[float, RecordedMarker]]] = {}
            for pos, marker in markers:
                row = int(round(pos))
                if row < self._written or row >= upto:
                    # already written (a late marker) or beyond the data: an event-only line
                    lines.append(_event_line(len(self.ch_names), [(pos, marker)], self.sfreq))
                else:
                    by_row.setdefault(row, []).append((pos, marker))
            micro = pend[:, : upto - self._written] * 1e6
            self._pend = [pend[:, upto - self._written :]]
            self._pend_ts = [pend_ts[upto - self._written :]]
            for j in range(micro.shape[1]):
                i = self._written + j
                ev = by_row.get(i, [])
                values = ",".join(f"{v:.4f}" for v in micro[:, j])
                ids = ":".join(str(m.code) for _, m in ev)
                dates = ":".join(f"{p / self.sfreq:.6f}" for p, _ in ev)
                durs = ":".join("0" for _ in ev)
                lines.append(f"{i / self.sfreq:.6f},{i // 32},{values},{ids},{dates},{durs}\n")
            self._written = upto
            if lines:
                os.write(self._fd, "".join(lines).encode())
                os.fsync(self._fd)

    # ---------------------------------------------------------------- the end
    def data(self) -> tuple[np.ndarray, np.ndarray]:
        """Everything received: ``(data (n_channels, n) volts, timestamps (n,))``."""
        with self._lock:
            if not self._chunks:
                return np.zeros((len(self.ch_names), 0)), np.zeros(0)
            if len(self._chunks) > 1:
                self._chunks = [np.concatenate(self._chunks, axis=1)]
            return self._chunks[0], self._all_stamps()

    def _all_stamps(self) -> np.ndarray:
        if len(self._stamps) > 1:
            self._stamps = [np.concatenate(self._stamps)]
        return self._stamps[0] if self._stamps else np.zeros(0)

    def onsets(self) -> np.ndarray:
        """Onset of every marker in seconds from the first sample, on the sample clock fitted
        around it (:func:`local_position`)."""
        with self._lock:
            stamps = self._all_stamps()
            return np.array(
                [local_position(stamps, m.timestamp) / self.sfreq for m in self.markers]
            )

    def to_raw(self):
        """The recording as :class:`mne.io.RawArray` (volts) with one annotation per SAP."""
        import mne

        from eeg.io._common import make_raw

        data, stamps = self.data()
        if data.shape[1] < 2:
            raise RigError("no EEG was recorded (did the source stream?)")
        raw = make_raw(data, self.sfreq, self.ch_names)
        onsets = self.onsets()
        duration = data.shape[1] / self.sfreq
        keep = [i for i, t in enumerate(onsets) if 0.0 <= t < duration]
        if len(keep) != len(onsets):
            logger.warning(
                "%d marker(s) fall outside the recorded data and are left out",
                len(onsets) - len(keep),
            )
        raw.set_annotations(
            mne.Annotations(
                onsets[keep], np.zeros(len(keep)), [self.markers[i].text for i in keep]
            ),
            verbose="error",
        )
        raw.info["description"] = self.description or None
        residual = stamps - (self.clock.origin + self.clock.period * np.arange(stamps.size))
        logger.info(
            "sample clock: %.6f Hz measured (%.6g nominal), arrival jitter max %.1f ms",
            1.0 / self.clock.period,
            self.sfreq,
            1e3 * float(np.abs(residual).max()),
        )
        return raw

    def close(self) -> Path:
        """Flush everything, close the continuous file and write the final one; returns it."""
        from eeg.io import write_recording

        with self._lock:
            if self.closed:
                return self.out
            self.flush(final=True)
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None
            self.closed = True
            raw = self.to_raw()
        write_recording(self.out, raw, overwrite=True)
        logger.info("wrote %s (%d SAP annotations)", self.out, len(raw.annotations))
        return self.out

    def abort(self) -> None:
        """Close the continuous file without writing the final one (it stays readable)."""
        with self._lock:
            if self._fd is not None:
                self.flush(final=True)
                os.close(self._fd)
                self._fd = None
            self.closed = True

    def marker_table(self) -> MarkerTable:
        return self.codebook.table()


def _event_line(n_channels: int, events, sfreq: float) -> str:
    ids = ":".join(str(m.code) for _, m in events)
    dates = ":".join(f"{p / sfreq:.6f}" for p, _ in events)
    durs = ":".join("0" for _ in events)
    t = events[0][0] / sfreq
    return f"{t:.6f},,{',' * (n_channels - 1)},{ids},{dates},{durs}\n"
