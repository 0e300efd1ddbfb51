"""Where the rig sends each SAP marker: BrainFlow's marker row, an LSL outlet, OpenViBE.

One marker per SAP, stamped the moment its frame is shown (:meth:`rig.session.ObservationSession.show`),
goes to every configured sink:

- :class:`BrainFlowMarkerSink`: ``BoardShim.insert_marker(code)``; BrainFlow writes the code
  into the marker row of the next sample it reads from the board;
- :class:`LSLMarkerSink`: the ``sap/v1`` text (:func:`eeg.markers.format_marker`) on an LSL
  ``Markers`` stream, timestamped with the onset (what LabRecorder records and what
  ``errp rig virtual-subject`` reacts to);
- :class:`OpenViBETCPSink`: a TCP tagging frame to OpenViBE's acquisition server (the
  paper's set-up), stamped by the server on arrival.

Numeric channels carry the code of :class:`MarkerCodebook`: ``1, 2, 3, ...`` in the order the
SAPs are shown, with the side-car table (:class:`eeg.markers.MarkerTable`) that maps codes
back to texts written next to the recording. OpenViBE can instead receive the lossy packed
code of :func:`eeg.markers.pack_sap_code` (``code="packed"``, the authors' scheme).
"""

from __future__ import annotations

import logging
import os
import threading
from pathlib import Path
from typing import Protocol

from eeg.markers import FIRST_MARKER_CODE, MarkerTable, pack_sap_code
from games.sap import SAP
from rig.errors import RigError
from rig.openvibe_tcp import DEFAULT_PORT

__all__ = [
    "BrainFlowMarkerSink",
    "LSLMarkerSink",
    "MarkerCodebook",
    "MarkerSink",
    "OpenViBETCPSink",
]

logger = logging.getLogger(__name__)


class MarkerCodebook:
    """Numeric codes for the marker texts of one session, and their side-car table.

    Codes count up from :data:`eeg.markers.FIRST_MARKER_CODE` (``1, 2, 3, ...``) in order of
    first appearance, as :meth:`eeg.markers.MarkerTable.from_texts` numbers texts (exact in
    BrainFlow's float64 marker row and OpenViBE's uint64 codes). Thread-safe.
    """

    def __init__(self) -> None:
        self._codes: dict[str, int] = {}
        self._lock = threading.Lock()

    def code_for(self, text: str) -> int:
        """The code of ``text``, assigning the next one on first use."""
        with self._lock:
            code = self._codes.get(text)
            if code is None:
                code = self._codes[text] = FIRST_MARKER_CODE + len(self._codes)
            return code

    def __len__(self) -> int:
        with self._lock:
            return len(self._codes)

    def table(self) -> MarkerTable:
        """The :class:`eeg.markers.MarkerTable` of every code assigned so far."""
        with self._lock:
            return MarkerTable({c: t for t, c in self._codes.items()})

    def write(self, path: str | Path) -> Path:
        """Write the side-car (``.json`` or ``.tsv``) atomically: a reader never sees half a file."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        table = self.table()
        text = table.to_json() if path.suffix == ".json" else table.to_tsv()
        with open(tmp, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        return path


class MarkerSink(Protocol):
    """Anything that takes the SAP markers of a session."""

    name: str

    def send(self, sap: SAP, text: str, code: int, timestamp: float) -> None:
        """Send one marker: the SAP, its text, its codebook code and the onset
        (:func:`rig.lsl.local_clock`, s)."""

    def close(self) -> None:
        """Release the sink."""


class BrainFlowMarkerSink:
    """``insert_marker(code)`` on a prepared, streaming BrainFlow board.

    Parameters
    ----------
    shim : brainflow.board_shim.BoardShim
        E.g. :attr:`rig.acquisition.BrainFlowSource.shim`.
    """

    name = "brainflow"

    def __init__(self, shim) -> None:
        self.shim = shim

    def send(self, sap: SAP, text: str, code: int, timestamp: float) -> None:
        self.shim.insert_marker(float(code))

    def close(self) -> None:
        self.shim = None


class LSLMarkerSink:
    """An LSL ``Markers`` outlet carrying the marker text, timestamped with the onset.

    Parameters
    ----------
    name : str
        Stream name (default ``errp-markers``; what the virtual subject and LabRecorder look for).
    source_id : str or None
        Unique id (default a fresh uuid).
    """

    name = "lsl"

    def __init__(self, name: str = "errp-markers", *, source_id: str | None = None) -> None:
        from rig.lsl import create_marker_outlet, new_source_id

        self.stream_name = name
        self.source_id = source_id or new_source_id("errp-markers")
        self.outlet = create_marker_outlet(name, source_id=self.source_id)

    def send(self, sap: SAP, text: str, code: int, timestamp: float) -> None:
        self.outlet.push_sample([text], timestamp)

    def wait_for_consumers(self, timeout: float) -> bool:
        """True once some inlet (a recorder, a virtual subject) is connected."""
        return bool(self.outlet.wait_for_consumers(timeout))

    def close(self) -> None:
        del self.outlet


class OpenViBETCPSink:
    """TCP tagging to OpenViBE's acquisition server (port
    :data:`rig.openvibe_tcp.DEFAULT_PORT` by default).

    Parameters
    ----------
    host, port : str, int
        The acquisition server.
    code : str
        ``"table"`` (the codebook code, lossless with the side-car) or ``"packed"``
        (:func:`eeg.markers.pack_sap_code`, the SAP in the code's bits).

    Raises
    ------
    RigError
        Nobody listens there.
    """

    name = "openvibe"

    def __init__(
        self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, code: str = "table"
    ) -> None:
        from rig.openvibe_tcp import TCPTagClient

        if code not in ("table", "packed"):
            raise RigError(f"OpenViBE code scheme must be 'table' or 'packed', got {code!r}")
        self.scheme = code
        self.client = TCPTagClient(host, port)

    def send(self, sap: SAP, text: str, code: int, timestamp: float) -> None:
        self.client.send(pack_sap_code(sap) if self.scheme == "packed" else code, 0)

    def close(self) -> None:
        self.client.close()
