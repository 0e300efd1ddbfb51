"""``errp upload`` and ``errp rig ...`` (live sessions on an EEG rig).

``errp rig`` has one subcommand per entry of :data:`RIG_SUBCOMMANDS`: a module exposing
``add_<name>_parser(rig_subparsers)`` (dashes become underscores) that adds its parser and
sets ``func(args) -> int``. A module that is not there yet gives a placeholder. The option
groups every live command shares (EEG source, marker sinks, display, output) are
:func:`add_source_arguments`, :func:`add_marker_arguments`, :func:`add_display_arguments`,
and :func:`session_from_args` turns them into a checked :class:`rig.session.ObservationSession`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import signal
import sys
import threading
from pathlib import Path

logger = logging.getLogger(__name__)

RIG_SUBCOMMANDS: tuple[tuple[str, str, str], ...] = (
    ("observe", "rig.cli", "record an open-loop observation session (the observed agent)"),
    ("virtual-subject", "rig.cli", "publish a simulated observer's live EEG over LSL"),
    ("train", "rig.live_train", "train the Bayesian DQN live from decoded ErrPs (full access)"),
    ("outbox", "rig.outbox", "list and flush the uploads waiting in the rig's outbox"),
)
"""``(subcommand, module, help while the module is missing)`` of ``errp rig``."""

GAMES = ("wobble", "catch", "maze")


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


def add_rig_parser(subparsers: argparse._SubParsersAction) -> None:
    """``errp rig``: the live rig commands (see :data:`RIG_SUBCOMMANDS`)."""
    import importlib

    parser = subparsers.add_parser(
        "rig",
        help="run live sessions on an EEG rig (observe, virtual-subject, train)",
        description=(
            "Live sessions on an EEG rig: show the game full screen, stamp a marker for every "
            "action on BrainFlow / LSL / OpenViBE TCP tagging, record continuously, upload. "
            "Without an amplifier, 'errp rig virtual-subject' publishes a simulated "
            "observer's EEG over LSL. Run 'errp rig COMMAND --help' for the options."
        ),
    )
    rig_sub = parser.add_subparsers(dest="rig_command", metavar="RIG_COMMAND")
    for name, module_name, help_text in RIG_SUBCOMMANDS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name is None or not module_name.startswith(error.name):
                raise
            module = None
        adder = getattr(module, f"add_{name.replace('-', '_')}_parser", None)
        if adder is not None:
            adder(rig_sub)
        else:
            sub = rig_sub.add_parser(name, help=f"{help_text} (not in this version yet)")
            sub.set_defaults(func=_not_yet(name, module_name))
    parser.set_defaults(func=lambda args: (parser.print_help(), 0)[1])


def _not_yet(name: str, module: str):
    def handler(args: argparse.Namespace) -> int:
        logger.error(
            "'errp rig %s' is not part of this version yet (it will live in %s)", name, module
        )
        return 2

    return handler


def add_upload_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "upload",
        help="upload session files to an ErrP Lab server",
        description=(
            "Upload EEG session files to an ErrP Lab server's rig API. Each file is validated "
            "by the server; a file the server already holds is reported, not duplicated. "
            "Get a token with 'python manage.py rig_token RIGNAME' on the server."
        ),
    )
    parser.add_argument(
        "files",
        nargs="+",
        metavar="FILE",
        help="FIF, EDF, BDF, BrainVision .zip, .csv or XDF files",
    )
    parser.add_argument(
        "--server",
        default=os.environ.get("ERRP_SERVER", "http://127.0.0.1:8000"),
        help="server URL (default %(default)s, env ERRP_SERVER)",
    )
    parser.add_argument(
        "--token",
        default=os.environ.get("ERRP_RIG_TOKEN"),
        help="the rig's API token (env ERRP_RIG_TOKEN)",
    )
    parser.add_argument("--subject", required=True, help="pseudonymous subject code, e.g. S01")
    parser.add_argument("--game", required=True, choices=("wobble", "catch", "maze"))
    parser.add_argument("--sfreq", type=float, help="refuse files not sampled at this rate (Hz)")
    parser.add_argument(
        "--retries", type=int, default=5, help="retries on network errors (default %(default)s)"
    )
    parser.add_argument("--json", action="store_true", help="print the server's answers as JSON")
    parser.set_defaults(func=upload_command)


def upload_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from rig.upload import UploadError, upload_file

    if not args.token:
        logger.error("no token: pass --token or set ERRP_RIG_TOKEN")
        return 2
    results, failures = [], 0
    for path in args.files:
        bar = tqdm(
            total=os.path.getsize(path) if os.path.isfile(path) else 0,
            unit="B",
            unit_scale=True,
            desc=os.path.basename(path),
            file=sys.stderr,
            disable=args.json,
        )
        try:
            result = upload_file(
                path, server=args.server, token=args.token, subject=args.subject, game=args.game,
                sfreq=args.sfreq, retries=args.retries, progress=lambda sent, total, bar=bar: bar.update(sent - bar.n),
            )  # fmt: skip
        except UploadError as error:
            bar.close()
            failures += 1
            logger.error("%s", error)
            results.append({"file": path, "error": str(error)})
            continue
        bar.close()
        verdict = "already on the server" if result.duplicate else "stored"
        results.append({"file": path, "status": result.status, **result.body})
        if not args.json:
            print(f"{path}: {verdict} as recording {result.recording_id}")
    if args.json:
        print(json.dumps(results, indent=2))
    return 1 if failures else 0


# --------------------------------------------------------------------------- shared options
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
        const="127.0.0.1:15361",
        metavar="HOST:PORT",
        help="also send OpenViBE TCP tagging to the acquisition server (default "
        "127.0.0.1:15361 when given without a value)",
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
        bf = Path(args.brainflow_file)
        session.recorder.table_paths.append(bf.with_name(bf.stem + ".markers.json"))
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
def add_observe_parser(rig_subparsers: argparse._SubParsersAction) -> None:
    parser = rig_subparsers.add_parser(
        "observe",
        help="record an open-loop observation session (the observed agent of the protocol)",
        description=(
            "The paper's recording protocol on a live rig: a fixation cross for --pause s, "
            "then the observed agent (optimal with probability 1 - p_err, else a random wrong "
            "action) takes one action every --interval s, each frame shown full screen with "
            "its SAP marker stamped the moment the flip returns on every sink (BrainFlow "
            "insert_marker, the LSL marker outlet, OpenViBE TCP tagging with --openvibe). The "
            "EEG is recorded continuously beside --out (a crash loses about a second) and "
            "written to --out with one annotation per action at the end. Esc or Q stops early "
            "(the recording is kept). Exit status: 0 done, 1 failed during the session or the "
            "upload, 2 a set-up problem found before the session started."
        ),
        epilog=(
            "examples: errp rig observe --game maze --subject S01 --out s01_maze.fif; "
            "errp rig observe --game catch --board CYTON_DAISY --serial-port /dev/ttyUSB0 "
            "--openvibe --subject S02 --out s02_catch.fif --upload https://lab.example "
            "--token $ERRP_RIG_TOKEN"
        ),
    )
    parser.add_argument("--game", required=True, choices=GAMES)
    g = parser.add_argument_group("protocol")
    g.add_argument(
        "--interval", type=positive_float, default=1.5, help="s between actions (default 1.5)"
    )
    g.add_argument(
        "--p-err", type=probability, default=0.2, help="probability of a wrong action (0.2)"
    )
    g.add_argument(
        "--pause", type=non_negative_float, default=10.0, help="s of fixation first (default 10)"
    )
    g.add_argument(
        "--n-actions",
        type=positive_int,
        default=300,
        help="actions in the session (default %(default)s)",
    )
    g.add_argument(
        "--duration", type=positive_float, help="or stop after this many seconds of actions"
    )
    g.add_argument("--seed", type=int, help="seeds the game and the agent")
    add_source_arguments(parser)
    add_marker_arguments(parser)
    add_display_arguments(parser)
    add_output_arguments(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=observe_command)


def observe_command(args: argparse.Namespace) -> int:
    from rig.errors import RigError
    from rig.observe import run_observation

    if args.upload is not None and not args.token:
        logger.error("--upload needs --token (or ERRP_RIG_TOKEN)")
        return 2
    from rig.outbox import flush_at_start

    flush_at_start(
        args.token, server=args.upload, folder=args.outbox
    )  # what a past session left waiting
    try:
        session = session_from_args(
            args, game=args.game, description=f"errp rig observe {args.game} subject {args.subject}"
        )
    except RigError as error:
        logger.error("%s", error)
        return 2
    print(
        f"source: {session.source.description}; markers: "
        f"{', '.join(s.name for s in session.sinks) or 'none'}; recording to "
        f"{session.recorder.csv_path}",
        file=sys.stderr,
    )
    stopped = threading.Event()
    _stop_on_signals(stopped.set)
    try:
        session.start()
        lsl_sink = session.lsl_sink
        wait = args.wait_for_consumer
        if wait > 0 and lsl_sink is not None and not lsl_sink.wait_for_consumers(wait):
            raise RigError(
                f"nobody reads the LSL markers {args.lsl_markers!r} after {wait:g} s "
                "(start LabRecorder or the virtual subject)"
            )
        # a SIGTERM stops the session between two actions; the pump reports it
        pump = session.display.pump
        session.display.pump = lambda: pump() and not stopped.is_set()
        result = run_observation(
            session,
            n_actions=args.n_actions,
            duration=args.duration,
            interval=args.interval,
            pause=args.pause,
            p_err=args.p_err,
            seed=args.seed,
            progress=not args.no_progress,
        )
        path = session.close()
    except RigError as error:
        session.abort()
        logger.error("%s", error)
        return 1
    except KeyboardInterrupt:
        session.abort()
        logger.error("interrupted; the continuous recording is %s", session.recorder.csv_path)
        return 1
    offsets = session.stamp_offsets()
    print(
        f"{result.n_shown} actions shown{' (stopped by the observer)' if result.stopped_by_observer else ''}; "
        f"recording {path}; marker stamp after flip: max {1e3 * offsets.max() if len(offsets) else 0:.2f} ms",
        file=sys.stderr,
    )
    if args.upload is not None:
        return upload_recording(args, path, args.game, session.sfreq)
    return 0


# --------------------------------------------------------------------------- virtual subject
def add_virtual_subject_parser(rig_subparsers: argparse._SubParsersAction) -> None:
    parser = rig_subparsers.add_parser(
        "virtual-subject",
        help="publish a simulated observer's live EEG over LSL, reacting to the markers",
        description=(
            "Stand in for a person wearing a cap: publish the EEG of a simulated observer "
            "(eeg.simulate) as an LSL EEG stream and react in real time to the SAP markers of "
            "the rig's LSL marker stream (ErrPs to the actions it perceives as errors). Start "
            "it first, then 'errp rig observe --board LSL --lsl-stream NAME'. Runs until "
            "Ctrl-C / SIGTERM or --duration. LSL stays on this machine (LSLAPICFG loopback)."
        ),
    )
    parser.add_argument(
        "--subject", required=True, help="S01..S05 (default cohort), a 12-cohort id, or a .json"
    )
    parser.add_argument(
        "--montage", choices=("cyton_daisy", "cyton"), default="cyton_daisy",
        help="channels and rate (default %(default)s: 16 ch at 125 Hz)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, help="seeds the EEG and the observer's trials")
    parser.add_argument("--name", default="errp-virtual-eeg", help="EEG stream name")
    parser.add_argument("--source-id", help="EEG stream source id (default a uuid)")
    parser.add_argument(
        "--markers", default="errp-markers", help="marker stream to follow (default %(default)s)"
    )
    parser.add_argument("--markers-source-id", help="only follow the marker stream with this id")
    parser.add_argument(
        "--latency",
        type=non_negative_float,
        default=0.05,
        help="s between a sample's stamp and its push",
    )
    parser.add_argument("--duration", type=positive_float, help="stop after this many seconds")
    parser.add_argument("--truth", metavar="JSONL", help="log each marker's hidden truth here")
    parser.add_argument(
        "--record", metavar="NPZ", help="save everything published to this .npz at the end"
    )
    parser.set_defaults(func=virtual_subject_command)


def virtual_subject_command(args: argparse.Namespace) -> int:
    from rig.errors import RigError
    from rig.virtual_subject import VirtualSubject, find_subject

    try:
        subject = find_subject(args.subject)
    except RigError as error:
        logger.error("%s", error)
        return 2
    vs = VirtualSubject(subject, montage=args.montage, seed=args.seed)
    stop = threading.Event()
    _stop_on_signals(stop.set)
    print(
        f"virtual subject {subject.subject_id}: LSL EEG stream {args.name!r} "
        f"({len(vs.ch_names)} ch, {vs.sfreq:g} Hz), following markers {args.markers!r}",
        file=sys.stderr,
        flush=True,
    )
    with contextlib.suppress(KeyboardInterrupt):
        vs.run(
            name=args.name,
            source_id=args.source_id,
            marker_name=args.markers,
            marker_source_id=args.markers_source_id,
            latency=args.latency,
            duration=args.duration,
            stop=stop,
            truth_path=args.truth,
            record_path=args.record,
        )
    print(f"{len(vs.truth)} markers reacted to", file=sys.stderr)
    return 0
