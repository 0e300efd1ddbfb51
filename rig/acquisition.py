"""EEG sources of the rig: BrainFlow boards and LSL inlets behind one small interface.

:class:`EEGSource` is what a session reads from: channel names, sampling rate, ``start()``,
``stop()`` and ``read()``, which returns what arrived since the last call as
``(data, timestamps)``: volts, shape ``(n_channels, n_samples)``, and seconds on
:func:`rig.lsl.local_clock`, shape ``(n_samples,)`` (possibly zero samples).

Sources check everything they can when they are *made* (the serial port exists and no other
process holds it, the board answers, the LSL stream is there and declares its channels) and
raise :class:`rig.errors.RigError` with the problem in words, so that a session never starts
on a wrong or silent device.

============================  =========================================================
source                        made by
============================  =========================================================
BrainFlow SYNTHETIC (default) ``BrainFlowSource("SYNTHETIC")``
OpenBCI Cyton (8 ch, 250 Hz)  ``BrainFlowSource("CYTON", serial_port="/dev/ttyUSB0")``
Cyton + Daisy (16 ch, 125 Hz) ``BrainFlowSource("CYTON_DAISY", serial_port=...)``
replay of a BrainFlow file    ``BrainFlowSource("PLAYBACK_FILE", file=..., master_board="CYTON_DAISY")``
an LSL EEG stream             ``LSLSource(name="...")`` (or ``source_id=`` / ``type=``)
============================  =========================================================
"""

from __future__ import annotations

import abc
import logging
import os
import stat
import time
from pathlib import Path

import numpy as np

import rig.lsl  # noqa: F401  (sets LSLAPICFG before pylsl)
from rig.errors import RigError

__all__ = [
    "BOARDS",
    "BrainFlowSource",
    "EEGSource",
    "LSLSource",
    "check_serial_port",
    "make_source",
]

logger = logging.getLogger(__name__)

BOARDS = {
    "SYNTHETIC": "SYNTHETIC_BOARD",
    "CYTON": "CYTON_BOARD",
    "CYTON_DAISY": "CYTON_DAISY_BOARD",
    "PLAYBACK_FILE": "PLAYBACK_FILE_BOARD",
}
"""Board names of ``errp rig --board`` and their BrainFlow ``BoardIds`` member."""

_SERIAL_BOARDS = ("CYTON", "CYTON_DAISY")
_MONTAGE_OF_BOARD = {"CYTON": "cyton", "CYTON_DAISY": "cyton_daisy"}


class EEGSource(abc.ABC):
    """Where a session's EEG comes from.

    Attributes
    ----------
    ch_names : list of str
        EEG channel labels, in the row order of :meth:`read`'s data.
    sfreq : float
        Nominal sampling rate, Hz.
    description : str
        One line saying what the source is (logged and written into the recording).
    """

    ch_names: list[str]
    sfreq: float
    description: str = ""
    finished: bool = False
    """True once a source with an end (a replayed file) has delivered all of it."""

    @abc.abstractmethod
    def start(self) -> None:
        """Start streaming (samples from now on are returned by :meth:`read`)."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop streaming and release the device (idempotent)."""

    @abc.abstractmethod
    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """What arrived since the last call.

        Returns
        -------
        data : ndarray, shape (n_channels, n_samples)
            Volts.
        timestamps : ndarray, shape (n_samples,)
            Seconds on :func:`rig.lsl.local_clock`.
        """

    def __enter__(self) -> EEGSource:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _empty(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((len(self.ch_names), 0)), np.zeros(0)


# --------------------------------------------------------------------------- serial ports
def _holders(device: str) -> list[int]:
    """Pids of other processes that have ``device`` open (Linux /proc scan; [] elsewhere)."""
    proc = Path("/proc")
    if not proc.is_dir():
        return []
    target = os.path.realpath(device)
    me = os.getpid()
    pids = []
    for entry in proc.iterdir():
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            for fd in (entry / "fd").iterdir():
                try:
                    if os.readlink(fd) == target:
                        pids.append(int(entry.name))
                        break
                except OSError:
                    continue
        except OSError:  # not ours to look at, or gone
            continue
    return pids


def _process_name(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return "?"


def check_serial_port(port: str | None, *, board: str = "CYTON") -> str:
    """Check that a serial port can be used by this process, or raise :class:`RigError`.

    Parameters
    ----------
    port : str or None
        E.g. ``/dev/ttyUSB0`` (the OpenBCI dongle) or ``COM3``.
    board : str
        Named in the messages.

    Returns
    -------
    port : str

    Raises
    ------
    RigError
        No port given, no such device, not a character device, no permission, or another
        process holds it open (named with its pid: the OpenBCI GUI or a second ``errp rig``).
    """
    if not port:
        raise RigError(f"board {board} needs a serial port: pass --serial-port (e.g. /dev/ttyUSB0)")
    if os.name != "posix" or not port.startswith("/"):
        return port  # COM ports: BrainFlow reports problems itself
    if not os.path.exists(port):
        present = sorted(str(p) for p in Path("/dev").glob("ttyUSB*")) + sorted(
            str(p) for p in Path("/dev").glob("ttyACM*")
        )
        hint = (
            f" (serial devices present: {', '.join(present)})"
            if present
            else (" (no /dev/ttyUSB* or /dev/ttyACM* present: is the dongle plugged in?)")
        )
        raise RigError(f"serial port {port} does not exist{hint}")
    mode = os.stat(port).st_mode
    if not stat.S_ISCHR(mode):
        raise RigError(f"{port} is not a serial device (not a character device)")
    if not os.access(port, os.R_OK | os.W_OK):
        raise RigError(
            f"no permission to open serial port {port} (add your user to the 'dialout' group)"
        )
    holders = _holders(port)
    if holders:
        who = ", ".join(f"pid {p} ({_process_name(p)})" for p in holders)
        raise RigError(f"serial port {port} is busy: it is open in {who}; close that program first")
    return port


# --------------------------------------------------------------------------- BrainFlow
class BrainFlowSource(EEGSource):
    """A BrainFlow board as an EEG source.

    The board is checked and its session prepared when the source is made; streaming starts
    with :meth:`start`. BrainFlow's timestamps (Unix seconds, taken when each sample was read
    from the board) are moved onto :func:`rig.lsl.local_clock` with the offset between the two
    clocks measured at :meth:`start`.

    Parameters
    ----------
    board : str
        ``"SYNTHETIC"``, ``"CYTON"``, ``"CYTON_DAISY"`` or ``"PLAYBACK_FILE"``.
    serial_port : str or None
        For CYTON / CYTON_DAISY.
    file : str or Path or None
        For PLAYBACK_FILE: a BrainFlow CSV (``DataFilter.write_file`` / file streamer).
    master_board : str or None
        For PLAYBACK_FILE: the board that recorded ``file`` (default ``"CYTON_DAISY"``).
    ch_names : list of str or None
        Channel labels; default the project's montage for the Cyton boards
        (:mod:`eeg.montages`), the board's own ``eeg_names`` otherwise.
    ring_buffer : int
        Samples BrainFlow keeps between two :meth:`read` calls.
    stream_to : str or Path or None
        Also let BrainFlow write everything it receives (all rows, the marker row included) to
        this CSV as it streams (BrainFlow's file streamer), readable by
        :func:`eeg.io.read_brainflow_csv`.
    loop : bool
        PLAYBACK_FILE only: start again at the end of the file.
    """

    def __init__(
        self,
        board: str = "SYNTHETIC",
        *,
        serial_port: str | None = None,
        file: str | Path | None = None,
        master_board: str | None = None,
        ch_names: list[str] | None = None,
        ring_buffer: int = 450_000,
        stream_to: str | Path | None = None,
        loop: bool = False,
    ) -> None:
        from brainflow.board_shim import BoardIds, BoardShim, BrainFlowError, BrainFlowInputParams

        board = board.upper()
        if board not in BOARDS:
            raise RigError(f"unknown board {board!r} (choose from {', '.join(BOARDS)})")
        self.board = board
        BoardShim.disable_board_logger()
        params = BrainFlowInputParams()
        descr_board = board
        if board in _SERIAL_BOARDS:
            params.serial_port = check_serial_port(serial_port, board=board)
        if board == "PLAYBACK_FILE":
            if file is None:
                raise RigError("board PLAYBACK_FILE needs --file (a BrainFlow CSV to replay)")
            file = Path(file)
            if not file.is_file():
                raise RigError(f"playback file {file} does not exist")
            descr_board = (master_board or "CYTON_DAISY").upper()
            if descr_board not in BOARDS or descr_board == "PLAYBACK_FILE":
                raise RigError(f"unknown master board {master_board!r} for PLAYBACK_FILE")
            params.file = str(file)
            params.master_board = BoardIds[BOARDS[descr_board]].value
            with open(file, "rb") as handle:
                self._file_rows = sum(1 for line in handle if line.strip())
            self._loop = bool(loop)
        self.board_id = BoardIds[BOARDS[board]].value
        self.descr_board_id = BoardIds[BOARDS[descr_board]].value
        descr = BoardShim.get_board_descr(self.descr_board_id)
        self.eeg_rows = list(descr["eeg_channels"])
        self.marker_row = int(descr["marker_channel"])
        self.timestamp_row = int(descr["timestamp_channel"])
        self.sfreq = float(descr["sampling_rate"])
        self.ch_names = self._channel_names(descr_board, descr, ch_names)
        self.description = (
            f"BrainFlow {board}"
            + (f" on {serial_port}" if board in _SERIAL_BOARDS else "")
            + (f" replaying {file} (recorded by {descr_board})" if board == "PLAYBACK_FILE" else "")
            + f", {len(self.ch_names)} ch at {self.sfreq:g} Hz"
        )
        self._delivered = 0
        self._ring = int(ring_buffer)
        self._stream_to = Path(stream_to) if stream_to is not None else None
        self._streaming = False
        self._offset = 0.0
        self.shim = BoardShim(self.board_id, params)
        try:
            self.shim.prepare_session()
        except BrainFlowError as error:
            raise RigError(self._explain(error, serial_port)) from None
        if board == "PLAYBACK_FILE":
            self.shim.config_board("new_timestamps")  # stamp samples at replay time
            self.shim.config_board("loopback_true" if loop else "loopback_false")
        logger.info("prepared %s", self.description)

    @staticmethod
    def _channel_names(board: str, descr: dict, ch_names: list[str] | None) -> list[str]:
        n = len(descr["eeg_channels"])
        if ch_names is not None:
            names = list(ch_names)
            if len(names) != n:
                raise RigError(
                    f"{len(names)} channel names given, board {board} has {n} EEG channels"
                )
            return names
        if board in _MONTAGE_OF_BOARD:
            from eeg.montages import get_montage

            return list(get_montage(_MONTAGE_OF_BOARD[board]).ch_names)
        if descr.get("eeg_names"):
            return descr["eeg_names"].split(",")
        return [f"EEG{i + 1}" for i in range(n)]

    def _explain(self, error, serial_port: str | None) -> str:
        code = getattr(error, "exit_code", None)
        reasons = {
            2: f"unable to open serial port {serial_port}",
            3: f"the board on {serial_port} did not answer (is it switched on, the dongle's switch on GPIO_6?)",
            17: "the board is not ready (switch it on, check the dongle)",
            13: "invalid arguments for this board",
        }
        why = reasons.get(code, str(error))
        return f"cannot start BrainFlow board {self.board}: {why} (BrainFlow: {error})"

    @property
    def marker_sink_shim(self):
        """The :class:`brainflow.board_shim.BoardShim` that ``insert_marker`` goes to."""
        return self.shim

    def start(self) -> None:
        from brainflow.board_shim import BrainFlowError

        if self._streaming:
            return
        streamer = f"file://{self._stream_to}:w" if self._stream_to is not None else ""
        try:
            self.shim.start_stream(self._ring, streamer)
        except BrainFlowError as error:
            raise RigError(
                f"BrainFlow board {self.board} did not start streaming: {error}"
            ) from None
        self._offset = _clock_offset()
        self._streaming = True

    def stop(self) -> None:
        if getattr(self, "shim", None) is None:
            return
        if self.shim is None:
            return
        try:
            if self._streaming:
                self.shim.stop_stream()
        finally:
            self._streaming = False
            if self.shim.is_prepared():
                self.shim.release_session()
            self.shim = None  # BoardShim.__del__ at interpreter exit fails noisily

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._streaming or self.shim is None:
            return self._empty()
        raw = self.shim.get_board_data()
        self._delivered += raw.shape[1]
        if self.board == "PLAYBACK_FILE" and not self._loop:
            self.finished = self._delivered >= self._file_rows
        if raw.shape[1] == 0:
            return self._empty()
        return raw[self.eeg_rows] * 1e-6, raw[self.timestamp_row] + self._offset


def _clock_offset() -> float:
    """``local_clock() - time.time()``, the smallest of a few bracketed readings."""
    from rig.lsl import local_clock

    best, offset = float("inf"), 0.0
    for _ in range(5):
        a = local_clock()
        wall = time.time()
        b = local_clock()
        if b - a < best:
            best, offset = b - a, (a + b) / 2.0 - wall
    return offset


# --------------------------------------------------------------------------- LSL
_UNITS = {
    "microvolts": 1e-6,
    "microvolt": 1e-6,
    "uv": 1e-6,
    "µv": 1e-6,
    "μv": 1e-6,
    "millivolts": 1e-3,
    "mv": 1e-3,
    "volts": 1.0,
    "volt": 1.0,
    "v": 1.0,
}


class LSLSource(EEGSource):
    """An LSL EEG stream (an amplifier's LSL app, OpenBCI GUI, ``errp rig virtual-subject``).

    The stream is resolved when the source is made (:class:`RigError` when it is absent or
    ambiguous); channel labels and units come from its XML description
    (``desc/channels/channel/label|unit``). Timestamps are moved onto this machine's
    :func:`rig.lsl.local_clock` by liblsl's clock synchronisation.

    Parameters
    ----------
    name, source_id, type : str or None
        How to find the stream (at least one; ``type`` defaults to ``"EEG"`` when neither of
        the others is given).
    timeout : float
        Seconds to look for it.
    unit : str or None
        Override the unit the stream declares (``"uV"``, ``"V"``); without one declared or
        given, microvolts are assumed (and logged).
    """

    def __init__(
        self,
        *,
        name: str | None = None,
        source_id: str | None = None,
        type: str | None = None,
        timeout: float = 5.0,
        unit: str | None = None,
        max_buffered: float = 360.0,
    ) -> None:
        import pylsl

        from rig.lsl import resolve_stream

        if not (name or source_id or type):
            type = "EEG"
        info = resolve_stream(name=name, source_id=source_id, type=type, timeout=timeout)
        self.inlet = pylsl.StreamInlet(
            info, max_buflen=int(max_buffered), processing_flags=pylsl.proc_clocksync
        )
        full = self.inlet.info(timeout=timeout)
        n = full.channel_count()
        if full.nominal_srate() <= 0:
            raise RigError(f"LSL stream {full.name()!r} has an irregular rate: not an EEG stream")
        if full.channel_format() == pylsl.cf_string:
            raise RigError(f"LSL stream {full.name()!r} carries strings: not an EEG stream")
        labels, units = [], []
        ch = full.desc().child("channels").child("channel")
        while not ch.empty():
            labels.append(ch.child_value("label"))
            units.append(ch.child_value("unit"))
            ch = ch.next_sibling("channel")
        if len(labels) != n or not all(labels):
            raise RigError(
                f"LSL stream {full.name()!r} does not name its {n} channels "
                "(desc/channels/channel/label); the recording needs 10-20 labels"
            )
        declared = {u.strip().lower() for u in units if u.strip()}
        if unit is not None:
            key = unit.strip().lower()
        elif len(declared) == 1:
            key = declared.pop()
        elif not declared:
            logger.warning("LSL stream %r declares no unit; assuming microvolts", full.name())
            key = "microvolts"
        else:
            raise RigError(f"LSL stream {full.name()!r} mixes units {sorted(declared)}")
        if key not in _UNITS:
            raise RigError(f"LSL stream {full.name()!r}: unknown unit {key!r} (known: uV, mV, V)")
        self.scale = _UNITS[key]
        self.ch_names = labels
        self.sfreq = float(full.nominal_srate())
        self.stream_name = full.name()
        self.source_id = full.source_id()
        self.description = (
            f"LSL stream {full.name()!r} (source {full.source_id()}), {n} ch at {self.sfreq:g} Hz"
        )
        self._open = False

    def start(self) -> None:
        if not self._open:
            self.inlet.open_stream(timeout=5.0)
            self.inlet.flush()
            self._open = True

    def stop(self) -> None:
        if self._open:
            self.inlet.close_stream()
            self._open = False

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._open:
            return self._empty()
        samples, stamps = self.inlet.pull_chunk(timeout=0.0, max_samples=100_000)
        if not stamps:
            return self._empty()
        data = np.asarray(samples, dtype=float).T * self.scale
        return data, np.asarray(stamps, dtype=float)


def make_source(
    board: str = "SYNTHETIC",
    *,
    serial_port: str | None = None,
    file: str | Path | None = None,
    master_board: str | None = None,
    lsl_name: str | None = None,
    lsl_source_id: str | None = None,
    lsl_timeout: float = 5.0,
    ch_names: list[str] | None = None,
    stream_to: str | Path | None = None,
) -> EEGSource:
    """The source a command line asks for: ``board="LSL"`` gives an :class:`LSLSource`,
    anything else a :class:`BrainFlowSource` (see their parameters)."""
    if board.upper() == "LSL":
        return LSLSource(name=lsl_name, source_id=lsl_source_id, timeout=lsl_timeout)
    return BrainFlowSource(
        board,
        serial_port=serial_port,
        file=file,
        master_board=master_board,
        ch_names=ch_names,
        stream_to=stream_to,
    )
