"""What the rig commands share (``errp rig observe``, ``train``, ``errp upload``): option
types that name the refused value, the source / marker / display / output options, and the
session, source and upload they build from parsed arguments."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
from pathlib import Path

from rig.openvibe_tcp import DEFAULT_PORT

OPENVIBE_LOCAL = f"127.0.0.1:{DEFAULT_PORT}"
"""Where ``--openvibe`` without a value sends its tags: OpenViBE's acquisition server here."""

logger = logging.getLogger(__name__)


# Option types: argparse then names the option and the value it refused, and exits with
# status 2 before anything starts.
def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def probability(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return value


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def http_url(text: str) -> str:
    from urllib.parse import urlsplit

    parts = urlsplit(text)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise argparse.ArgumentTypeError(f"must be an http:// or https:// URL, got {text!r}")
    return text


def add_source_arguments(parser: argparse.ArgumentParser) -> None:
    """``--board`` and what each board needs (serial port, playback file, LSL stream)."""
    g = parser.add_argument_group("EEG source")
    g.add_argument(
        "--board",
        default="SYNTHETIC",
        type=str.upper,
        choices=("SYNTHETIC", "CYTON", "CYTON_DAISY", "PLAYBACK_FILE", "LSL"),
        help="BrainFlow board, or LSL for an amplifier that publishes an LSL EEG stream "
        "(default %(default)s: BrainFlow's synthetic board)",
    )
    g.add_argument("--serial-port", help="CYTON / CYTON_DAISY: the dongle, e.g. /dev/ttyUSB0")
    g.add_argument("--file", help="PLAYBACK_FILE: the BrainFlow CSV to replay")
    g.add_argument(
        "--master-board",
        default="CYTON_DAISY",
        type=str.upper,
        help="PLAYBACK_FILE: the board that recorded --file (default %(default)s)",
    )
    g.add_argument("--lsl-stream", metavar="NAME", help="LSL: the EEG stream's name")
    g.add_argument("--lsl-source-id", metavar="ID", help="LSL: the EEG stream's source id")
    g.add_argument(
        "--lsl-timeout",
        type=positive_float,
        default=5.0,
        help="LSL: seconds to look for the stream",
    )
    g.add_argument(
        "--channels",
        help="comma-separated 10-20 labels of the board's EEG rows (default: the project's "
        "Cyton montages, the board's own names otherwise)",
    )
    g.add_argument(
        "--brainflow-file",
        metavar="CSV",
        help="BrainFlow boards: also stream every board row (marker row included) to this "
        "BrainFlow CSV as it arrives (its side-car code table is written beside it)",
    )


def add_marker_arguments(parser: argparse.ArgumentParser) -> None:
    """Where markers go: LSL outlet, OpenViBE TCP tagging, BrainFlow marker row."""
    g = parser.add_argument_group("markers (one per action, stamped at the flip)")
    g.add_argument(
        "--lsl-markers",
        default="errp-markers",
        metavar="NAME",
        help="name of the LSL marker outlet (default %(default)s); 'none' for no outlet",
    )
    g.add_argument("--lsl-markers-source-id", metavar="ID", help="its source id (default a uuid)")
    g.add_argument(
        "--openvibe",
        nargs="?",
        const=OPENVIBE_LOCAL,
        metavar="HOST:PORT",
        help="also send OpenViBE TCP tagging to the acquisition server (default "
        f"{OPENVIBE_LOCAL} when given without a value)",
    )
    g.add_argument(
        "--openvibe-code",
        choices=("table", "packed"),
        default="table",
        help="event codes for OpenViBE: the session's code table (lossless with the side-car, "
        "default) or the SAP packed into the code's bits (the authors' scheme)",
    )
    g.add_argument(
        "--no-brainflow-markers",
        action="store_true",
        help="do not insert_marker() on the BrainFlow board",
    )
    g.add_argument(
        "--wait-for-consumer",
        type=float,
        default=0.0,
        metavar="S",
        help="before the first action, wait up to S s for a consumer of the LSL markers "
        "(LabRecorder, a virtual subject) and fail without one",
    )


def add_display_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("display")
    g.add_argument(
        "--display",
        choices=("pygame", "dummy", "none"),
        default="pygame",
        help="pygame: the game full screen (default); dummy: pygame on SDL's dummy driver "
        "(no pixels reach a screen); none: no display at all",
    )
    g.add_argument("--windowed", action="store_true", help="a 1024x768 window, not full screen")


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("recording and upload")
    g.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="final recording: .fif (default), .edf or .vhdr; the continuous OpenViBE CSV "
        "(FILE's stem + .openvibe.csv) is written beside it as the session runs",
    )
    g.add_argument("--overwrite", action="store_true", help="replace existing output files")
    g.add_argument("--subject", required=True, help="pseudonymous subject code, e.g. S01")
    g.add_argument(
        "--upload",
        metavar="URL",
        type=http_url,
        help="upload the recording to this ErrP Lab server at the end (through the outbox)",
    )
    g.add_argument(
        "--token",
        default=os.environ.get("ERRP_RIG_TOKEN"),
        help="the rig's API token (env ERRP_RIG_TOKEN)",
    )
    g.add_argument(
        "--outbox",
        metavar="DIR",
        help="where uploads wait until the server has them (default $ERRP_RIG_OUTBOX, else "
        "~/.local/share/errp/outbox)",
    )


def source_from_args(args: argparse.Namespace):
    """The :class:`rig.acquisition.EEGSource` the options ask for (checked; RigError if not)."""
    from rig.acquisition import make_source

    channels = [c.strip() for c in args.channels.split(",")] if args.channels else None
    return make_source(
        args.board,
        serial_port=args.serial_port,
        file=args.file,
        master_board=args.master_board,
        lsl_name=args.lsl_stream,
        lsl_source_id=args.lsl_source_id,
        lsl_timeout=args.lsl_timeout,
        ch_names=channels,
        stream_to=getattr(args, "brainflow_file", None),
    )


def session_from_args(args: argparse.Namespace, *, game: str, description: str = ""):
    """A checked, not yet started :class:`rig.session.ObservationSession` from the shared
    options (source, markers, display, --out). Raises :class:`rig.errors.RigError`."""
    from rig.display import make_display
    from rig.errors import RigError
    from rig.session import ObservationSession, SinkSettings

    if args.brainflow_file and args.board == "LSL":
        raise RigError("--brainflow-file is for BrainFlow boards, not --board LSL")
    if args.brainflow_file and Path(args.brainflow_file).exists() and not args.overwrite:
        raise RigError(f"{args.brainflow_file} exists (choose another file, or --overwrite)")
    source = source_from_args(args)
    display = None
    try:
        sinks = SinkSettings(
            brainflow=not args.no_brainflow_markers,
            lsl_name=None if args.lsl_markers.lower() == "none" else args.lsl_markers,
            lsl_source_id=args.lsl_markers_source_id,
            openvibe=args.openvibe,
            openvibe_code=args.openvibe_code,
        )
        display = make_display(args.display, fullscreen=not args.windowed)
        session = ObservationSession(
            source,
            args.out,
            game=game,
            display=display,
            sinks=sinks,
            overwrite=args.overwrite,
            description=description,
        )
    except BaseException:
        source.stop()
        if display is not None:
            display.close()
        raise
    if args.brainflow_file:
        # the code table beside BrainFlow's own file, kept current as the session runs, so
        # that eeg.io.read_brainflow_csv reads it with the SAP annotations
        from eeg.io.suffixes import MARKER_SIDECARS

        bf = Path(args.brainflow_file)
        session.recorder.table_paths.append(bf.with_name(bf.stem + MARKER_SIDECARS[0]))
    return session


def _stop_on_signals(stop) -> None:
    def handler(signum, frame):
        stop()

    signal.signal(signal.SIGTERM, handler)


def upload_recording(args: argparse.Namespace, path, game: str, sfreq: float | None) -> int:
    """Send ``path`` to ``args.upload`` through the rig's outbox; the exit status.

    The file is first kept in the outbox (:mod:`rig.outbox`), so a network failure leaves it
    waiting for the next ``errp rig`` start instead of losing it; a 409 answer (the server
    holds it already) counts as sent, so a retry never duplicates it.
    """
    from rig.outbox import Outbox

    entry = Outbox(args.outbox).send(
        path, server=args.upload, token=args.token, subject=args.subject, game=game, sfreq=sfreq
    )
    if entry.status == "sent":
        verdict = "already on the server" if entry.answer.get("status") == 409 else "stored"
        print(f"{path}: {verdict} as recording {entry.answer.get('id')}")
        return 0
    if entry.status == "pending":
        print(
            f"{path}: not uploaded yet ({entry.last_error}); kept in the outbox, retried at "
            "the next 'errp rig' start (or 'errp rig outbox --flush')",
            file=sys.stderr,
        )
        return 0
    logger.error("upload refused: %s", entry.last_error)
    return 1


# --------------------------------------------------------------------------- observe
