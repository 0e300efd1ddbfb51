"""OpenViBE TCP tagging: the client the rig stamps markers with, and a server that speaks it.

OpenViBE's acquisition server takes software tags on TCP port 15361 (the "TCP Tagging"
plugin, enabled in the driver's preferences): each tag is three little-endian uint64,
reserved 0, the event (stimulation) code, and a timestamp, 0 meaning "stamp it on arrival"
(:func:`eeg.markers.tcp_tag_frame`). The paper's games sent one tag per SAP this way.

:class:`TCPTagClient` is the rig's side. :class:`TCPTaggingServer` receives tags the way the
acquisition server does and stamps each one on arrival with :func:`rig.lsl.local_clock`; it
stands in for OpenViBE in tests and benchmarks, and is a quick way to check a lab's tagging
set-up (``python -m rig.openvibe_tcp --port 15361`` prints the tags it receives).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import socket
import sys
import threading
from dataclasses import dataclass

from eeg.markers import parse_tcp_tag_frame, tcp_tag_frame
from rig.errors import RigError

__all__ = ["DEFAULT_PORT", "ReceivedTag", "TCPTagClient", "TCPTaggingServer"]

logger = logging.getLogger(__name__)

DEFAULT_PORT = 15361
"""OpenViBE acquisition server's TCP tagging port."""
FRAME_BYTES = 24


class TCPTagClient:
    """A connection to an OpenViBE acquisition server's TCP tagging port.

    Parameters
    ----------
    host : str
        Where the acquisition server runs (default this machine).
    port : int
        Its TCP tagging port (15361 unless changed in OpenViBE's preferences).
    timeout : float
        Seconds to wait for the connection.

    Raises
    ------
    RigError
        Nobody listens there (is the acquisition server running, with TCP tagging on?).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, timeout: float = 3.0):
        self.host, self.port = host, int(port)
        try:
            self.sock = socket.create_connection((host, self.port), timeout=timeout)
        except OSError as error:
            raise RigError(
                f"no OpenViBE TCP tagging server at {host}:{self.port} ({error.strerror or error}): "
                "start the acquisition server and enable 'TCP Tagging' in its driver preferences"
            ) from None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.settimeout(timeout)

    def send(self, code: int, timestamp: int = 0) -> None:
        """Send one tag (``timestamp=0``: the server stamps it on arrival).

        Raises
        ------
        RigError
            The connection broke.
        """
        try:
            self.sock.sendall(tcp_tag_frame(code, timestamp))
        except OSError as error:
            raise RigError(
                f"OpenViBE TCP tagging connection to {self.host}:{self.port} lost: {error}"
            ) from None

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()


@dataclass(frozen=True)
class ReceivedTag:
    """One tag as the server received it."""

    code: int
    """The event code."""
    timestamp: int
    """The timestamp field of the frame (0 = stamp on arrival)."""
    arrival: float
    """:func:`rig.lsl.local_clock` when the whole frame had arrived, s."""


class TCPTaggingServer:
    """A TCP tagging server like OpenViBE's acquisition server's, on a thread.

    Accepts any number of clients, reads 24-byte frames, checks them
    (:func:`eeg.markers.parse_tcp_tag_frame`) and keeps each as a :class:`ReceivedTag`.
    Malformed frames (reserved field not 0) are counted in :attr:`errors` and the
    connection is closed, as a strict server would.

    Parameters
    ----------
    host : str
        Interface to listen on (loopback by default).
    port : int
        0 picks a free port (read it from :attr:`port`).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT) -> None:
        self._listener = socket.create_server((host, int(port)))
        self.host = host
        self.port = self._listener.getsockname()[1]
        self.tags: list[ReceivedTag] = []
        self.errors: list[str] = []
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._accept = threading.Thread(target=self._serve, name="tcp-tagging-accept", daemon=True)

    def __enter__(self) -> TCPTaggingServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> TCPTaggingServer:
        self._accept.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            self._listener.close()
        for thread in [self._accept, *self._threads]:
            thread.join(timeout=2.0)

    def wait_for(self, n: int, timeout: float = 5.0) -> list[ReceivedTag]:
        """Block until ``n`` tags have arrived (or ``timeout``); returns the tags so far."""
        with self._changed:
            self._changed.wait_for(lambda: len(self.tags) >= n, timeout=timeout)
            return list(self.tags)

    def _serve(self) -> None:
        self._listener.settimeout(0.2)
        while not self._stop.is_set():
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            thread = threading.Thread(target=self._client, args=(conn,), daemon=True)
            self._threads.append(thread)
            thread.start()

    def _client(self, conn: socket.socket) -> None:
        from rig.lsl import local_clock

        conn.settimeout(0.2)
        buf = b""
        with conn:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(4096)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if not chunk:
                    return
                now = local_clock()
                buf += chunk
                while len(buf) >= FRAME_BYTES:
                    frame, buf = buf[:FRAME_BYTES], buf[FRAME_BYTES:]
                    try:
                        code, ts = parse_tcp_tag_frame(frame)
                    except ValueError as error:
                        with self._changed:
                            self.errors.append(str(error))
                            self._changed.notify_all()
                        return
                    with self._changed:
                        self.tags.append(ReceivedTag(code, ts, now))
                        self._changed.notify_all()


def main(argv: list[str] | None = None) -> int:
    """``python -m rig.openvibe_tcp``: print the tags a TCP tagging client sends."""
    parser = argparse.ArgumentParser(
        prog="python -m rig.openvibe_tcp",
        description="Listen like OpenViBE's acquisition server's TCP tagging plugin and print "
        "each tag received (code, timestamp field, arrival on the LSL clock).",
    )
    parser.add_argument("--host", default="127.0.0.1", help="interface (default %(default)s)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="port (default %(default)s)")
    args = parser.parse_args(argv)
    server = TCPTaggingServer(args.host, args.port).start()
    print(f"listening on {server.host}:{server.port}; Ctrl-C to stop", file=sys.stderr)
    seen = 0
    try:
        while True:
            tags = server.wait_for(seen + 1, timeout=1.0)
            for tag in tags[seen:]:
                print(f"{tag.arrival:.6f}\tcode={tag.code}\ttimestamp={tag.timestamp}", flush=True)
            seen = len(tags)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
