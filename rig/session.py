"""A live observation session: acquisition, continuous recording, display and markers.

:class:`ObservationSession` is the one object both ``errp rig observe`` (the observed agent
of the recording protocol) and ``errp rig train`` (the learning agent) drive:

- :meth:`~ObservationSession.start` starts the EEG source and a background thread that reads
  it every ``poll_interval`` s, appends to the continuous recording
  (:class:`rig.recorder.SessionRecorder`) and calls the chunk listeners;
- :meth:`~ObservationSession.show` draws the frame of one SAP, stamps its marker the moment
  the flip returns on every configured sink (BrainFlow ``insert_marker``, the LSL marker
  outlet, OpenViBE TCP tagging) and in the recording, calls the marker listeners and returns
  the onset (:func:`rig.lsl.local_clock`);
- :meth:`~ObservationSession.close` waits for the EEG of the last ``tail`` seconds, stops
  everything and writes the final file with one annotation per SAP; returns its path.

Listeners (for the online decoder and the live trainer):

- ``add_chunk_listener(fn)``: ``fn(data, timestamps)`` with ``data`` (n_channels, n) volts and
  ``timestamps`` (n,) local clock, called on the acquisition thread for every non-empty
  chunk, in order;
- ``add_marker_listener(fn)``: ``fn(sap, text, onset)`` called on the thread that called
  :meth:`show`, right after the marker went to the sinks.

A listener that raises is logged and kept; the recording goes on.

Everything that can be wrong is checked when the session is *made* (the source when it is
made, the output files, the OpenViBE server, the display), never after the first action.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from games.sap import SAP
from rig.acquisition import BrainFlowSource, EEGSource
from rig.display import Display, FrameRenderer, NullDisplay, sleep_until
from rig.errors import RigError
from rig.lsl import local_clock
from rig.markers_out import (
    BrainFlowMarkerSink,
    LSLMarkerSink,
    MarkerCodebook,
    MarkerSink,
    OpenViBETCPSink,
)
from rig.recorder import SessionRecorder

__all__ = ["ChunkListener", "MarkerListener", "ObservationSession", "ShownMarker", "SinkSettings"]

logger = logging.getLogger(__name__)

ChunkListener = Callable[[np.ndarray, np.ndarray], None]
MarkerListener = Callable[[SAP, str, float], None]


@dataclass
class SinkSettings:
    """Which marker sinks a session uses.

    Attributes
    ----------
    brainflow : bool
        ``insert_marker`` on the board when the source is a BrainFlow board.
    lsl_name : str or None
        Name of the LSL marker outlet (None: no outlet).
    lsl_source_id : str or None
        Its source id (default a fresh uuid).
    openvibe : str or None
        ``host:port`` of an OpenViBE acquisition server's TCP tagging (None: not used).
    openvibe_code : str
        ``"table"`` (codebook codes) or ``"packed"`` (:func:`eeg.markers.pack_sap_code`).
    """

    brainflow: bool = True
    lsl_name: str | None = "errp-markers"
    lsl_source_id: str | None = None
    openvibe: str | None = None
    openvibe_code: str = "table"


@dataclass(frozen=True)
class ShownMarker:
    """One SAP as it was shown."""

    sap: SAP
    text: str
    code: int
    onset: float
    """Flip time, :func:`rig.lsl.local_clock` s."""
    stamped: float
    """Time the last sink had taken the marker, local clock s (``stamped - onset`` is the
    display-to-marker offset of the software path)."""


@dataclass
class _Stats:
    reads: int = 0
    samples: int = 0
    listener_errors: int = 0
    gaps: list[float] = field(default_factory=list)


class ObservationSession:
    """A live session on a rig (see the module docstring).

    Parameters
    ----------
    source : EEGSource
        Already made (and so checked); the session starts and stops it.
    out : str or Path
        The final recording (``.fif``, ``.edf``, ``.vhdr``); the continuous CSV goes beside it.
    game : str
        The game shown (the display's renderer).
    display : Display or None
        Default :class:`rig.display.NullDisplay`.
    sinks : SinkSettings or None
        Marker sinks (default: BrainFlow if the source is a board, and an LSL outlet).
    extra_sinks : list of MarkerSink
        More sinks (anything with ``send(sap, text, code, timestamp)`` and ``close()``).
    poll_interval : float
        Seconds between two reads of the source.
    flush_interval : float
        Seconds between two writes of the continuous file.
    stall_timeout : float
        No EEG for this long stops the session with an error.
    tail : float
        Seconds of EEG recorded after the last onset before :meth:`close` writes the file.
    overwrite : bool
        Replace existing output files.
    description : str
        Written into the recording.
    """

    def __init__(
        self,
        source: EEGSource,
        out: str | Path,
        *,
        game: str,
        display: Display | None = None,
        sinks: SinkSettings | None = None,
        extra_sinks: list[MarkerSink] | None = None,
        poll_interval: float = 0.01,
        flush_interval: float = 1.0,
        stall_timeout: float = 5.0,
        tail: float = 1.0,
        overwrite: bool = False,
        description: str = "",
    ) -> None:
        self.source = source
        self.game = game
        self.display = display or NullDisplay()
        self.poll_interval = float(poll_interval)
        self.stall_timeout = float(stall_timeout)
        self.tail = float(tail)
        self.codebook = MarkerCodebook()
        self.recorder = SessionRecorder(
            out,
            source.ch_names,
            source.sfreq,
            codebook=self.codebook,
            flush_interval=flush_interval,
            overwrite=overwrite,
            description=description or f"errp-lab rig session, {game}, {source.description}",
        )
        self.renderer = FrameRenderer(game)
        self.sinks: list[MarkerSink] = []
        self.lsl_sink: LSLMarkerSink | None = None
        settings = sinks or SinkSettings()
        try:
            if settings.brainflow and isinstance(source, BrainFlowSource):
                self.sinks.append(BrainFlowMarkerSink(source.shim))
            if settings.openvibe:
                host, _, port = settings.openvibe.rpartition(":")
                if not port.isdigit():
                    raise RigError(f"--openvibe must be HOST:PORT, got {settings.openvibe!r}")
                self.sinks.append(
                    OpenViBETCPSink(host or "127.0.0.1", int(port), code=settings.openvibe_code)
                )
            if settings.lsl_name:
                self.lsl_sink = LSLMarkerSink(settings.lsl_name, source_id=settings.lsl_source_id)
                self.sinks.append(self.lsl_sink)
        except Exception:
            for sink in self.sinks:
                sink.close()
            raise
        self.sinks.extend(extra_sinks or [])
        self.shown: list[ShownMarker] = []
        self.error: BaseException | None = None
        self.stats = _Stats()
        self._chunk_listeners: list[ChunkListener] = []
        self._marker_listeners: list[MarkerListener] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._started = False
        self._closed = False
        self.start_time: float | None = None

    # ---------------------------------------------------------------- properties
    @property
    def ch_names(self) -> list[str]:
        return list(self.source.ch_names)

    @property
    def sfreq(self) -> float:
        return float(self.source.sfreq)

    def add_chunk_listener(self, fn: ChunkListener) -> None:
        """Call ``fn(data, timestamps)`` for every chunk of EEG (acquisition thread)."""
        self._chunk_listeners.append(fn)

    def add_marker_listener(self, fn: MarkerListener) -> None:
        """Call ``fn(sap, text, onset)`` for every SAP shown (the caller's thread)."""
        self._marker_listeners.append(fn)

    # ---------------------------------------------------------------- life cycle
    def __enter__(self) -> ObservationSession:
        return self.start()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def start(self) -> ObservationSession:
        """Start the source, the continuous file and the acquisition thread."""
        if self._started:
            return self
        self.recorder.open()
        self.source.start()
        self.start_time = local_clock()
        self._started = True
        self._thread = threading.Thread(target=self._acquire, name="rig-acquisition", daemon=True)
        self._thread.start()
        logger.info("session started: %s -> %s", self.source.description, self.recorder.out)
        return self

    def _acquire(self) -> None:
        last_data = local_clock()
        try:
            while not self._stop.is_set():
                data, stamps = self.source.read()
                now = local_clock()
                self.stats.reads += 1
                if stamps.size:
                    self.stats.samples += stamps.size
                    last_data = now
                    self.recorder.add_chunk(data, stamps)
                    for fn in list(self._chunk_listeners):
                        try:
                            fn(data, stamps)
                        except Exception:  # noqa: BLE001 - a listener never stops the recording
                            self.stats.listener_errors += 1
                            logger.exception("chunk listener %r failed", fn)
                elif self.source.finished:
                    logger.info("%s: the source has delivered everything", self.source.description)
                    self.recorder.flush(now)
                    return
                elif now - last_data > self.stall_timeout:
                    raise RigError(
                        f"no EEG from {self.source.description} for {self.stall_timeout:g} s "
                        "(amplifier off, dongle unplugged, stream gone?)"
                    )
                self.recorder.maybe_flush(now)
                self._stop.wait(self.poll_interval)
        except BaseException as error:  # noqa: BLE001 - reported by show()/close()
            self.error = error
            logger.error("acquisition stopped: %s", error)

    def _check(self) -> None:
        if not self._started:
            raise RigError("the session is not started")
        if self._closed:
            raise RigError("the session is closed")
        if self.error is not None:
            raise RigError(f"acquisition failed: {self.error}") from self.error

    # ---------------------------------------------------------------- showing
    def fixation(self, text: str = "") -> float:
        """Show the fixation cross (the pause before the first action)."""
        return self.display.fixation(text)

    def wait_until(self, t: float) -> bool:
        """Keep the display responsive until ``local_clock() >= t``; False if the observer
        asked to stop (Esc / Q / closing the window)."""
        self._check()
        return sleep_until(t, self.display.pump)

    def show(self, sap: SAP) -> float:
        """Show the frame of ``sap`` and stamp its marker everywhere; returns the onset.

        Parameters
        ----------
        sap : games.sap.SAP
            The action just taken (its ``next_state`` is drawn).

        Returns
        -------
        onset : float
            :func:`rig.lsl.local_clock` when the flip returned, s.
        """
        from eeg.markers import format_marker

        self._check()
        text = format_marker(sap)
        frame, normal = self.renderer.frames(sap)
        if isinstance(self.display, NullDisplay):
            onset = self.display.present(frame)
        else:
            onset = self.display.present(frame, normal=normal)
        code = self.recorder.add_marker(sap, text, onset)
        for sink in self.sinks:
            sink.send(sap, text, code, onset)
        stamped = local_clock()
        self.shown.append(ShownMarker(sap, text, code, onset, stamped))
        for fn in list(self._marker_listeners):
            try:
                fn(sap, text, onset)
            except Exception:  # noqa: BLE001
                self.stats.listener_errors += 1
                logger.exception("marker listener %r failed", fn)
        return onset

    # ---------------------------------------------------------------- the end
    def _wait_for_tail(self, timeout: float) -> None:
        if not self.shown:
            return
        target = self.shown[-1].onset + self.tail
        deadline = local_clock() + timeout
        while self.error is None and local_clock() < deadline:
            last = self.recorder.last_timestamp()
            if last is not None and last >= target:
                return
            self.display.pump()
            time.sleep(0.01)
        if self.error is None:
            logger.warning(
                "EEG of the last %.1f s after the final onset did not all arrive", self.tail
            )

    def _stop_all(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for sink in self.sinks:
            try:
                sink.close()
            except Exception:  # noqa: BLE001
                logger.exception("closing marker sink %s", getattr(sink, "name", sink))
        try:
            self.source.stop()
        finally:
            self.display.close()
            self.renderer.close()

    def close(self) -> Path:
        """Wait for the tail of EEG, stop, and write the final recording; returns its path.

        Raises
        ------
        RigError
            The acquisition had failed (the continuous file holds what was recorded).
        """
        if self._closed:
            return self.recorder.out
        if not self._started:
            raise RigError("the session was never started")
        self._wait_for_tail(self.tail + 5.0)
        self._stop_all()
        self._closed = True
        if self.error is not None:
            self.recorder.abort()
            raise RigError(
                f"acquisition failed: {self.error}; what was recorded is in "
                f"{self.recorder.csv_path}"
            ) from self.error
        return self.recorder.close()

    def abort(self) -> None:
        """Stop without writing the final file (the continuous file stays readable)."""
        if self._closed:
            return
        self._stop_all()
        self._closed = True
        self.recorder.abort()

    def stamp_offsets(self) -> np.ndarray:
        """``stamped - onset`` of every SAP shown, s (the software display-to-marker offset)."""
        return np.array([m.stamped - m.onset for m in self.shown])
