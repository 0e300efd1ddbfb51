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
import sys
import threading

from errp.subcommands import add_subcommands
from games.observed_agent import ACTION_INTERVAL_S, INITIAL_PAUSE_S, P_ERR
from games.sap import GAMES
from rig.cli_options import (
    _stop_on_signals,
    add_display_arguments,
    add_marker_arguments,
    add_output_arguments,
    add_source_arguments,
    non_negative_float,
    positive_float,
    positive_int,
    probability,
    session_from_args,
    upload_recording,
)

logger = logging.getLogger(__name__)

RIG_SUBCOMMANDS: tuple[tuple[str, str, str], ...] = (
    ("observe", "rig.cli", "record an open-loop observation session (the observed agent)"),
    ("virtual-subject", "rig.cli", "publish a simulated observer's live EEG over LSL"),
    ("train", "rig.live_train", "train the Bayesian DQN live from decoded ErrPs (full access)"),
    ("outbox", "rig.outbox", "list and flush the uploads waiting in the rig's outbox"),
)
"""``(subcommand, module, help while the module is missing)`` of ``errp rig``."""


def add_rig_parser(subparsers: argparse._SubParsersAction) -> None:
    """``errp rig``: the live rig commands (see :data:`RIG_SUBCOMMANDS`)."""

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
    add_subcommands(rig_sub, RIG_SUBCOMMANDS)
    parser.set_defaults(func=lambda args: (parser.print_help(), 0)[1])


def add_upload_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "upload",
        help="upload session files to an ErrP Lab server",
        description=(
            "Upload EEG session files to an ErrP Lab server's rig API. Each file is validated "
            "by the server; a file the server already holds is reported, not duplicated. "
            "Files that belong together go as one recording: a BrainVision .vhdr with the "
            ".eeg and .vmrk it names, a .csv with its <name>.markers.json. "
            "Get a token with 'python manage.py rig_token RIGNAME' on the server."
        ),
    )
    parser.add_argument(
        "files",
        nargs="+",
        metavar="FILE",
        help="FIF, EDF, BDF, BrainVision .vhdr (or .zip), .csv or XDF files; side-cars "
        "(.vmrk, .eeg, .markers.json) given too are sent with their recording",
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
    parser.add_argument(
        "--subject",
        help="pseudonymous subject code, e.g. S01 (default: from each file's name, "
        "sub-01 or S01 in it)",
    )
    parser.add_argument(
        "--game",
        default="auto",
        choices=(*GAMES, "auto"),
        help="the game played (default auto: what each file's markers say)",
    )
    parser.add_argument(
        "--markers",
        help="marker code table (.json/.tsv) of a CSV recording (default: "
        "<name>.markers.json beside it); one recording file only",
    )
    parser.add_argument("--sfreq", type=float, help="refuse files not sampled at this rate (Hz)")
    events = parser.add_argument_group(
        "recordings of another dataset (events that are not ErrP Lab markers)"
    )
    events.add_argument(
        "--error-events", metavar="CODES",
        help="comma-separated event codes (as the file has them; * patterns) that are errors, "
        "e.g. target or 'S 96'; stored with the recording",
    )  # fmt: skip
    events.add_argument(
        "--correct-events", metavar="CODES",
        help="comma-separated event codes that are correct, e.g. standard or 'S 1*'",
    )  # fmt: skip
    events.add_argument(
        "--task",
        help="the dataset's task, e.g. oddball (default: task-<label> in the file's name, "
        "else custom); the recording is decoded per task",
    )
    parser.add_argument(
        "--simulated", action=argparse.BooleanOptionalAction, default=None,
        help="say the sessions are simulated (or, --no-simulated, recorded from people); "
        "default: what the file says",
    )  # fmt: skip
    parser.add_argument(
        "--retries", type=int, default=5, help="retries on network errors (default %(default)s)"
    )
    parser.add_argument("--json", action="store_true", help="print the server's answers as JSON")
    parser.set_defaults(func=upload_command)


def recordings_of(paths: list[str]) -> list[str]:
    """The recordings among ``paths``: the partners and side-cars of a recording also given
    (a .vhdr's .vmrk and .eeg, a .set's .fdt, a .csv's .markers.json, a BIDS recording's
    _events.tsv) travel with it, not on their own (:func:`eeg.io.suffixes.files_of`); a
    folder stands for the recordings of its BIDS dataset (one that has none stays, and its
    upload says why)."""
    from eeg.io import RecordingError
    from eeg.io.bids_dataset import bids_recordings
    from eeg.io.suffixes import files_of

    given = []
    for p in paths:
        try:
            given += [str(r) for r in bids_recordings(p)] if os.path.isdir(p) else [p]
        except RecordingError:
            given.append(p)
    return list(files_of(given))


def upload_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from rig.upload import UploadError, subject_from_name, upload_file

    if not args.token:
        logger.error("no token: pass --token or set ERRP_RIG_TOKEN")
        return 2
    files = recordings_of(args.files)
    if (args.error_events is None) != (args.correct_events is None):
        given, missing = (
            ("--error-events", "--correct-events")
            if args.correct_events is None
            else ("--correct-events", "--error-events")
        )
        logger.error("%s needs %s too (which events are the other class)", given, missing)
        return 2
    if args.task is not None and args.error_events is None:
        logger.error("--task names the task of mapped events: give --error-events and "
                     "--correct-events too")  # fmt: skip
        return 2
    if args.markers and len(files) != 1:
        logger.error("--markers goes with one recording file, got %d", len(files))
        return 2
    unnamed = [p for p in files if not (args.subject or subject_from_name(p))]
    if unnamed:
        logger.error(
            "no subject for %s: pass --subject or name the file like S01_maze.fif",
            ", ".join(unnamed),
        )
        return 2
    results, failures = [], 0
    for path in files:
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
                path, server=args.server, token=args.token, game=args.game, markers=args.markers,
                subject=args.subject or subject_from_name(path), sfreq=args.sfreq,
                error_events=args.error_events, correct_events=args.correct_events,
                task=args.task, simulated=args.simulated, retries=args.retries, progress=lambda sent, total, bar=bar: bar.update(sent - bar.n),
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
            where = (
                f" as recording {result.recording_id}" if result.recording_id is not None else ""
            )
            said = f" ({result.body.get('message')})" if result.duplicate else ""
            print(f"{path}: {verdict}{where}{said}")
    if args.json:
        print(json.dumps(results, indent=2))
    return 1 if failures else 0


# --------------------------------------------------------------------------- shared options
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
        "--interval",
        type=positive_float,
        default=ACTION_INTERVAL_S,
        help="s between actions (default %(default)g)",
    )
    g.add_argument(
        "--p-err",
        type=probability,
        default=P_ERR,
        help="probability of a wrong action (%(default)g)",
    )
    g.add_argument(
        "--pause",
        type=non_negative_float,
        default=INITIAL_PAUSE_S,
        help="s of fixation first (default %(default)g)",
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
