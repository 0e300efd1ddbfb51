"""Online ErrP decoding: one label per SAP as soon as its epoch window has been recorded.

The rig feeds an :class:`OnlineDecoder` the continuous EEG (``push_chunk(data, timestamps)``
from the acquisition thread) and the SAP markers (``push_marker(sap, onset)`` from the
display, on the same clock: :func:`pylsl.local_clock`). A marker's sample is its position on the
least-squares sample clock of the stream's timestamps (:class:`rig.recorder.SampleClock`,
the clock the session's recorder places the file's annotations with). For each SAP, as soon
as the sample at ``onset + tmax`` (0.8 s) has arrived, the decoder

1. cuts the raw window from ``onset + window_start - pre_pad`` (the 0.2 s baseline and
   ``pre_pad`` = the model's ``online_pad``, 3 s, of history) to ``onset + tmax`` -- no
   sample after the epoch is waited for;
2. band-passes and epochs it with the model's own preprocessing settings
   (:func:`eeg.preprocessing.epoch_window`: the zero-phase Butterworth of the offline
   pipeline, run on the window);
3. decodes it with the stored model (:class:`eeg.decoding.ErrPDecoder`, Algorithm 1);
4. publishes an :class:`OnlineLabel` to every callback and, optionally, on an LSL marker
   outlet (:data:`rig.label_text.LABEL_PREFIX` text, see :func:`rig.label_text.format_label`).

Why the window and not a causal filter: on simulated sessions a model trained offline on
zero-phase epochs (what the platform's decoder jobs store) keeps its AUC on these windows
(0.939 vs 0.935 offline, 95.5 % identical labels, S02 maze, 400 actions), while a causal
IIR run along the stream loses 0.04 AUC unless the model is retrained on causal epochs
(``benchmarks/bench_rig_latency.py``, section ``filters``).

Offline == online: :func:`rig.replay.decode_recording` decodes a recorded file by the very same code
path (same window, same filter, same model), so replaying a session (BrainFlow's
PLAYBACK_FILE board) gives the labels offline decoding of the file gives (tested).

A model that does not fit the stream (channels missing, another sampling rate, another
epoch length) is refused when the decoder is built (:class:`eeg.models.ModelMismatch`, from
:func:`eeg.models.check_model_fits`), before any session starts. Where the model comes from
is :mod:`rig.model_source`; the label text, :mod:`rig.label_text`; offline replay,
:mod:`rig.replay`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from eeg.markers import format_marker
from eeg.models import check_model_fits, model_preprocessing
from eeg.preprocessing import PreprocessingSettings, epoch_window
from games.sap import SAP
from rig.label_text import LABEL_PREFIX, OnlineLabel, format_label
from rig.model_source import load_online_model

__all__ = ["OnlineDecoder", "decode_window"]

logger = logging.getLogger(__name__)


# --------------------------------------------------------------------------- the decoder
class _Pending:
    __slots__ = ("onset", "sample", "sap", "ticket")

    def __init__(self, ticket: int, sap: SAP, onset: float | None, sample: int | None):
        self.ticket, self.sap, self.onset, self.sample = ticket, sap, onset, sample


def _pylsl():
    """pylsl, imported after :mod:`rig.lsl` (which sets the loopback ``LSLAPICFG``)."""
    with contextlib.suppress(ImportError):
        import rig.lsl  # noqa: F401
    import pylsl

    return pylsl


def _default_clock() -> Callable[[], float]:
    return _pylsl().local_clock


class OnlineDecoder:
    """Decode each SAP as soon as its window has arrived; publish the label.

    Parameters
    ----------
    model : ErrPDecoder
        A fitted model with metadata (:func:`load_online_model`).
    ch_names : sequence of str
        The stream's channel names (the model's channels are picked by name).
    sfreq : float
        The stream's nominal rate, Hz (must equal the model's).
    pre_pad : float or None
        Seconds of history filtered before the baseline (default: the model's
        ``online_pad``, 3 s). Near the start of the stream the window starts at its first
        sample, offline too.
    buffer_s : float
        Seconds of signal kept (markers older than that cannot be decoded any more).
    lsl_outlet : bool or str
        Publish labels on an LSL string marker stream; a str is its name (default name
        ``ErrPLabels``, type ``Markers``).
    source_id : str or None
        LSL ``source_id`` of the label stream (default: derived from the name).
    clock : callable or None
        The stream clock (default :func:`pylsl.local_clock`).
    onset_clock : str
        How a marker time becomes a sample: ``"fit"`` (default) rounds its position on the
        least-squares sample clock ``t_i = a + b i`` of every timestamp so far
        (:class:`rig.recorder.SampleClock`, the one the session's recorder places the
        file's annotations with, so live and recorded onsets agree and arrival jitter does
        not move them); ``"nearest"``: the sample with the nearest timestamp.

    Notes
    -----
    Thread-safe: chunks and markers may come from different threads. A label is decoded by
    whichever call completes its window (usually the acquisition thread's ``push_chunk``)
    and callbacks run in that thread: keep them short.
    """

    def __init__(
        self,
        model,
        ch_names: Sequence[str],
        sfreq: float,
        *,
        pre_pad: float | None = None,
        buffer_s: float = 60.0,
        lsl_outlet: bool | str = False,
        source_id: str | None = None,
        clock: Callable[[], float] | None = None,
        onset_clock: str = "fit",
    ) -> None:
        self.model = model
        self.picks = check_model_fits(model, ch_names, sfreq)
        self.ch_names = list(ch_names)
        self.sfreq = float(sfreq)
        self.settings = model_preprocessing(model)
        self.pre_pad = self.settings.online_pad if pre_pad is None else float(pre_pad)
        fs = self.sfreq
        self._i_start = int(round(self.settings.window_start * fs)) - int(round(self.pre_pad * fs))
        self._i_end = int(round(self.settings.tmax * fs))
        self._capacity = max(int(math.ceil(buffer_s * fs)), self._i_end - self._i_start + 2)
        self._data = np.zeros((len(self.picks), self._capacity))
        self._ts = np.zeros(self._capacity)
        self._n = 0  # samples pushed so far
        self._t_first = math.nan  # timestamp of the first sample
        if onset_clock not in ("fit", "nearest"):
            raise ValueError(f"onset_clock must be 'fit' or 'nearest', got {onset_clock!r}")
        self._clock = None
        if onset_clock == "fit":
            from rig.recorder import SampleClock

            self._clock = SampleClock(self.sfreq)
        self._pending: list[_Pending] = []
        self._tickets = 0
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._callbacks: list[Callable[[OnlineLabel], None]] = []
        self.labels: list[OnlineLabel] = []
        """Every label published, in order of publication."""
        self.dropped: list[tuple[SAP, str]] = []
        """SAPs that could not be decoded, with the reason."""
        self._by_ticket: dict[int, OnlineLabel | str] = {}
        self.clock = clock or _default_clock()
        self._outlet = None
        if lsl_outlet:
            self._outlet = self._make_outlet(
                lsl_outlet if isinstance(lsl_outlet, str) else "ErrPLabels", source_id
            )
        self._warm_up()

    def _warm_up(self) -> None:
        """Decode one seeded noise window, so that the first SAP of a session does not pay
        for the filter design, lazy imports and first-call set-up (~30 ms)."""
        n = self._i_end - self._i_start + 1
        noise = np.random.default_rng(0).standard_normal((len(self.picks), n)) * 1e-5
        decode_window(self.model, noise, self.sfreq, -self._i_start, self.settings)

    # -- set-up ---------------------------------------------------------------------
    @classmethod
    def from_source(cls, source, ch_names, sfreq, *, token=None, **kwargs) -> OnlineDecoder:
        """Load the model from a file or platform URL, check it, build the decoder."""
        return cls(load_online_model(source, token=token), ch_names, sfreq, **kwargs)

    def _make_outlet(self, name: str, source_id: str | None):
        pylsl = _pylsl()
        info = pylsl.StreamInfo(
            name, "Markers", 1, pylsl.IRREGULAR_RATE, pylsl.cf_string, source_id or f"errp-{name}"
        )
        desc = info.desc()
        desc.append_child_value("format", LABEL_PREFIX)
        desc.append_child_value("model", str(self.model.metadata_.get("source", "")))
        return pylsl.StreamOutlet(info)

    @property
    def outlet(self):
        """The LSL outlet of the labels (None without ``lsl_outlet``)."""
        return self._outlet

    def add_callback(self, fn: Callable[[OnlineLabel], None]) -> None:
        """Call ``fn(label)`` for every label published from now on."""
        self._callbacks.append(fn)

    def attach(self, session, *, markers: bool = True) -> OnlineDecoder:
        """Listen to a :class:`rig.session.ObservationSession`: its chunks and (``markers``)
        the SAPs it shows. Attach before ``session.start()`` so the decoder sees the stream
        from its first sample, as the recording does. Attaching twice does nothing."""
        attached = self.__dict__.setdefault("_attached", set())
        if id(session) in attached:
            return self
        attached.add(id(session))
        session.add_chunk_listener(self.push_chunk)
        if markers:
            session.add_marker_listener(lambda sap, text, onset: self.push_marker(sap, onset))
        return self

    @property
    def n_samples(self) -> int:
        """Samples pushed so far."""
        return self._n

    # -- input ----------------------------------------------------------------------
    def push_chunk(self, data: np.ndarray, timestamps: np.ndarray) -> list[OnlineLabel]:
        """Append samples; decode every SAP whose window is now complete.

        Parameters
        ----------
        data : ndarray, shape (n_channels, n_samples)
            Volts, every channel of the stream (``ch_names`` order).
        timestamps : ndarray, shape (n_samples,)
            Stream-clock time of each sample, s, increasing.

        Returns
        -------
        labels : list of OnlineLabel
            The labels this chunk completed (also published).
        """
        data = np.asarray(data, dtype=float)
        timestamps = np.asarray(timestamps, dtype=float)
        if data.ndim != 2 or data.shape[0] != len(self.ch_names):
            raise ValueError(
                f"chunk must be ({len(self.ch_names)} channels, n), got shape {data.shape}"
            )
        if timestamps.shape != (data.shape[1],):
            raise ValueError(f"{data.shape[1]} samples but {timestamps.shape} timestamps")
        n = data.shape[1]
        if n == 0:
            return []
        with self._lock:
            if self._n == 0:
                self._t_first = float(timestamps[0])
            if self._clock is not None:
                self._clock.update(timestamps)
            if n > self._capacity:
                data, timestamps = data[:, -self._capacity :], timestamps[-self._capacity :]
                self._n += n - self._capacity
                n = self._capacity
            idx = (self._n + np.arange(n)) % self._capacity
            self._data[:, idx] = data[self.picks]
            self._ts[idx] = timestamps
            self._n += n
            jobs = self._take_ready()
        return self._run(jobs)

    def push_marker(
        self, sap: SAP, onset: float | None = None, *, sample: int | None = None
    ) -> int:
        """Register a SAP shown at ``onset`` (stream clock, s) or at stream sample ``sample``.

        Returns
        -------
        ticket : int
            Its number, for :meth:`wait`.
        """
        if (onset is None) == (sample is None):
            raise ValueError("give the SAP's onset time or its sample, not both")
        with self._lock:
            ticket = self._tickets
            self._tickets += 1
            self._pending.append(_Pending(ticket, sap, onset, sample))
            jobs = self._take_ready()
        self._run(jobs)
        return ticket

    # -- the work -------------------------------------------------------------------
    def _sample_of(self, onset: float) -> int | None:
        """The onset's sample once the samples around it are in (else None); -1 before the
        stream's first sample."""
        first = max(0, self._n - self._capacity)
        last_ts = self._ts[(self._n - 1) % self._capacity]
        if last_ts < onset:
            return None
        dt = 1.0 / self.sfreq
        if onset < self._t_first - dt:
            return -1
        if self._clock is not None:  # the fitted sample clock, as the recorder places markers
            return max(0, int(round(self._clock.position(onset))))
        order = (np.arange(first, self._n)) % self._capacity
        ts = self._ts[order]
        if onset < ts[0] - dt:
            return first - 1  # older than the buffer
        k = int(np.searchsorted(ts, onset))
        if k > 0 and onset - ts[k - 1] <= ts[k] - onset:
            k -= 1
        return first + k

    def _take_ready(self) -> list[tuple[_Pending, np.ndarray, int, float] | tuple[_Pending, str]]:
        """Under the lock: the pending SAPs whose window is complete, with their windows."""
        jobs: list = []
        if self._n == 0:
            return jobs
        still = []
        first = max(0, self._n - self._capacity)
        for p in self._pending:
            if p.onset is not None and (p.sample is None or self._clock is not None):
                # on the fitted clock the place is re-estimated until the window is complete
                # (the fit only improves as samples come in)
                p.sample = self._sample_of(p.onset)
                if p.sample is None:
                    still.append(p)
                    continue
            if p.sample < 0:
                jobs.append((p, "shown before the stream's first sample"))
                continue
            end = p.sample + self._i_end
            if end >= self._n:
                still.append(p)
                continue
            start = max(0, p.sample + self._i_start)
            if start < first or p.sample < first:
                jobs.append((p, "its window is no longer buffered"))
                continue
            idx = np.arange(start, end + 1) % self._capacity
            onset = p.onset if p.onset is not None else self._ts[p.sample % self._capacity]
            window_end = float(self._ts[end % self._capacity])
            jobs.append((p, self._data[:, idx], p.sample - start, window_end, float(onset)))
        self._pending = still
        return jobs

    def _drop(self, pending: _Pending, reason: str) -> None:
        logger.warning("SAP %s not decoded: %s", format_marker(pending.sap), reason)
        with self._cond:
            self.dropped.append((pending.sap, reason))
            self._by_ticket[pending.ticket] = reason
            self._cond.notify_all()

    def _run(self, jobs) -> list[OnlineLabel]:
        out = []
        for job in jobs:
            if len(job) == 2:
                self._drop(*job)
                continue
            pending, window, onset_index, window_end, onset = job
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                decision, probability = decode_window(
                    self.model, window, self.sfreq, onset_index, self.settings
                )
            except ValueError as exc:  # e.g. NaN samples of an amplifier drop-out
                self._drop(pending, f"decoding failed ({exc})")
                continue
            decode_s, decode_cpu = time.perf_counter() - t0, time.thread_time() - c0
            label = OnlineLabel(
                sap=pending.sap,
                ticket=pending.ticket,
                onset=onset,
                onset_sample=int(pending.sample),
                errp=int(decision > 0),
                decision=decision,
                probability=probability,
                window_end=window_end,
                published=self.clock(),
                decode_s=decode_s,
                decode_cpu_s=decode_cpu,
            )
            self._publish(label)
            out.append(label)
        return out

    def _publish(self, label: OnlineLabel) -> None:
        if self._outlet is not None:
            self._outlet.push_sample([format_label(label)], label.onset)
        with self._cond:
            self.labels.append(label)
            self._by_ticket[label.ticket] = label
            self._cond.notify_all()
        for fn in list(self._callbacks):
            try:
                fn(label)
            except Exception:  # a broken listener must not stop decoding
                logger.exception("label callback %r failed", fn)

    # -- output ---------------------------------------------------------------------
    def wait(self, ticket: int, timeout: float | None = None) -> OnlineLabel:
        """Block until the SAP of ``ticket`` is decoded; return its label.

        Raises
        ------
        TimeoutError
            No label within ``timeout`` s (no data arriving?).
        RuntimeError
            The SAP could not be decoded (the reason is named).
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while ticket not in self._by_ticket:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    raise TimeoutError(
                        f"no label for SAP #{ticket} after {timeout:.1f} s "
                        f"({self._n} samples received)"
                    )
                self._cond.wait(left)
            result = self._by_ticket[ticket]
        if isinstance(result, str):
            raise RuntimeError(f"SAP #{ticket} could not be decoded: {result}")
        return result

    @property
    def n_pending(self) -> int:
        """SAPs waiting for their window."""
        with self._lock:
            return len(self._pending)

    def close(self) -> None:
        """Report SAPs still waiting for data as dropped; close the LSL outlet."""
        with self._cond:
            for p in self._pending:
                self.dropped.append((p.sap, "the stream ended before its window"))
                self._by_ticket[p.ticket] = "the stream ended before its window"
            self._pending = []
            self._cond.notify_all()
        self._outlet = None


def decode_window(
    model, window: np.ndarray, sfreq: float, onset_index: int, settings: PreprocessingSettings
) -> tuple[float, float]:
    """Filter, epoch and decode one raw window (the shared online/offline path).

    Parameters
    ----------
    model : ErrPDecoder
    window : ndarray, shape (n_channels, n_samples)
        Raw volts in the model's channel order, ending at the epoch's last sample.
    sfreq : float
    onset_index : int
        Sample of the SAP onset inside ``window``.
    settings : PreprocessingSettings
        The model's.

    Returns
    -------
    decision, probability : float
        Decision value (> 0 = ErrP) and the Platt-scaled ErrP probability.
    """
    epoch = epoch_window(window, sfreq, onset_index, settings)
    decision = float(model.decision_function(epoch[None])[0])
    platt = float(model.pipeline_[-1].platt_)
    return decision, float(1.0 / (1.0 + math.exp(-platt * decision)))
