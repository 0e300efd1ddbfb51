"""``errp simulate`` and ``errp decode ...``: sub-commands for the ``errp`` console script.

The lead's ``errp/cli.py`` wires them in::

    sub = parser.add_subparsers(dest="command")
    eeg.cli.add_simulate_parser(sub)
    eeg.cli.add_decode_parser(sub)
    args = parser.parse_args(); sys.exit(args.func(args))

Every handler takes the parsed ``args`` and returns an exit code: 0 success, 2 bad input
(the message, naming the file and the problem, goes to stderr). ``--json`` prints one JSON
document on stdout; progress bars go to stderr. Heavy modules are imported inside the
handlers so ``errp --help`` stays fast.

Examples::

    errp simulate --out data/sim --games maze,catch --subjects 5 --format fif
    errp decode cv data/sim/sub-S01/*_eeg.fif --json
    errp decode zeroshot --train data/sim/sub-S01/*catch*.fif --test data/sim/sub-S01/*maze*.fif
    errp decode fit data/sim/sub-S01/*catch*.fif --out s01.errp.npz
    errp decode apply s01.errp.npz data/sim/sub-S01/*maze*.fif --json

A dataset of another lab (its own event codes, a task of its own)::

    errp decode events sub-01_task-oddball_eeg.vhdr
    errp decode cv sub-01_task-oddball_eeg.vhdr --error-events "S 96" --correct-events "S 1*" \
        --band 1 10 --window 0 0.8 --baseline none --classifier lr --json
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
from pathlib import Path

from eeg.io.suffixes import WRITE_SUFFIXES

__all__ = ["add_decode_parser", "add_simulate_parser", "main"]

logger = logging.getLogger(__name__)


JSON_HELP = "print the result as JSON on stdout (and nothing else there)"
QUIET_HELP = "no progress bar"


class CLIError(Exception):
    """Bad input; the message is printed and the exit code is 2."""


def _emit(args, payload, text: str) -> None:
    out = getattr(args, "result_stream", None) or sys.stdout
    if getattr(args, "json", False):
        json.dump(payload, out, indent=1, allow_nan=False, default=_json_default)
        out.write("\n")
    else:
        out.write(text.rstrip("\n") + "\n")


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _run(handler):
    """Wrap a handler: known errors -> message on stderr, exit code 2."""

    def wrapped(args) -> int:
        from threadpoolctl import threadpool_limits

        from eeg.io.base import RecordingError
        from eeg.markers import MarkerError
        from eeg.models import ModelError
        from eeg.preprocessing import PreprocessingError

        # With --json, stdout carries the JSON and nothing else: whatever a reader prints
        # there (MNE's "Finding 'sfreq' from header file", for one) goes to stderr.
        args.result_stream = sys.stdout
        quiet_stdout = (
            contextlib.redirect_stdout(sys.stderr)
            if getattr(args, "json", False)
            else contextlib.nullcontext()
        )
        try:
            # many tiny matrices: BLAS threads only add overhead (measured 4x on 2 cores)
            with threadpool_limits(limits=1, user_api="blas"), quiet_stdout:
                return handler(args)
        except (CLIError, RecordingError, MarkerError, PreprocessingError, ModelError) as exc:
            sys.stderr.write(f"errp: error: {exc}\n")
            return 2

    wrapped.__name__ = handler.__name__
    wrapped.__doc__ = handler.__doc__
    return wrapped


def _progress(iterable, *, desc: str, total: int | None = None, quiet: bool = False):
    from tqdm import tqdm

    return tqdm(
        iterable,
        desc=desc,
        total=total,
        file=sys.stderr,
        disable=True if quiet else None,
        leave=False,
    )


# --------------------------------------------------------------------------- simulate
def add_simulate_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``simulate`` to an argparse subparsers object; returns its parser."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate observation sessions of a cohort of simulated observers",
        description="Write one simulated observation session per subject and game, plus each "
        "subject's parameters (sub-XX_params.json) beside its recordings.",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--games", default="maze,catch,wobble", help="comma-separated games (default: all three)"
    )
    p.add_argument(
        "--cohort",
        choices=["cohort5", "cohort12"],
        default=None,
        help="a named cohort (default: --subjects)",
    )
    p.add_argument(
        "--subjects",
        type=int,
        default=5,
        help="number of subjects of the default cohort seed (default 5)",
    )
    p.add_argument(
        "--cohort-seed",
        type=int,
        default=None,
        help="seed of the cohort (default: the calibrated one)",
    )
    p.add_argument(
        "--n-actions",
        type=int,
        default=500,
        help="actions per session (default 500, about 12.5 min)",
    )
    p.add_argument("--montage", choices=["cyton_daisy", "cyton"], default="cyton_daisy")
    p.add_argument(
        "--format",
        choices=[*sorted(WRITE_SUFFIXES), "bids"],
        default="fif",
        dest="fmt",
        help="file format (default fif); bids: an EEG-BIDS dataset in --out, written as the "
        "platform's export writes it (EDF, outcome events, SAP columns)",
    )
    p.add_argument(
        "--line-freq",
        type=float,
        choices=[50.0, 60.0],
        default=None,
        help="bids only: the power-line frequency to record (Hz; default n/a)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="session seed (combined with subject and game)"
    )
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--json", action="store_true", help="print the written files as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run(simulate_handler))
    return p


def simulate_handler(args) -> int:
    """Handler of ``errp simulate``."""
    import numpy as np

    from eeg import simulate
    from eeg.io import write_recording
    from games.sap import GAMES

    games = [g.strip() for g in args.games.split(",") if g.strip()]
    bad = [g for g in games if g not in GAMES]
    if bad or not games:
        raise CLIError(
            f"unknown game(s) {', '.join(bad) or '(none)'}; choose from {', '.join(GAMES)}"
        )
    if args.n_actions < 1:
        raise CLIError("--n-actions must be at least 1")
    if args.cohort == "cohort12":
        subjects = simulate.cohort12(
            **({"seed": args.cohort_seed} if args.cohort_seed is not None else {})
        )
    else:
        if args.subjects < 1:
            raise CLIError("--subjects must be at least 1")
        seed = simulate.COHORT5_SEED if args.cohort_seed is None else args.cohort_seed
        subjects = simulate.cohort(5 if args.cohort == "cohort5" else args.subjects, seed=seed)
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    jobs = [(s, g) for s in subjects for g in games]
    for subject, game in _progress(jobs, desc="simulate", total=len(jobs), quiet=args.quiet):
        # BIDS keeps what is not data (the simulated subject's parameters) under sourcedata/
        folder = args.out / ("sourcedata" if args.fmt == "bids" else f"sub-{subject.subject_id}")
        folder.mkdir(exist_ok=True)
        params = subject.write_json(folder / f"sub-{subject.subject_id}_params.json")
        seed = int(
            np.random.SeedSequence(
                [args.seed, subject.params.seed, GAMES.index(game)]
            ).generate_state(1)[0]
        )
        raw = simulate.simulate_session(
            subject, game, args.n_actions, montage=args.montage, seed=seed
        )
        if args.fmt == "bids":
            from eeg.bids import write_bids_recording

            label = "".join(ch for ch in subject.subject_id if ch.isalnum())
            bids_path = write_bids_recording(
                raw, args.out, subject=label, task=game, line_freq=args.line_freq
            )
            written.append({"subject": subject.subject_id, "game": game, "path": str(bids_path.fpath), "params": str(params),
                            "seed": seed, "n_saps": len(raw.annotations)})  # fmt: skip
            continue
        path = (
            folder / f"sub-{subject.subject_id}_game-{game}_eeg{WRITE_SUFFIXES[args.fmt]}"
        )  # BIDS
        kw = {"board": _board_for(args.montage)} if args.fmt == "brainflow" else {}
        out = write_recording(path, raw, args.fmt, overwrite=args.overwrite, **kw)
        written.append({"subject": subject.subject_id, "game": game, "path": str(out), "params": str(params),
                        "seed": seed, "n_saps": len(raw.annotations)})  # fmt: skip
    if args.fmt == "bids":
        from eeg.bids import finish_dataset

        finish_dataset(
            args.out,
            name="ErrP Lab simulated cohort",
            readme="Simulated EEG of observers watching an agent play grid games (ErrP Lab, "
            "errp simulate). Each events.tsv row is one action of the agent: trial_type is "
            "the oracle's outcome, the other columns the state-action pair (events.json).\n",
            source_metadata={"simulated": True, "seed": args.seed, "files": written},
        )
    _emit(args, {"files": written}, "\n".join(w["path"] for w in written))
    return 0


def _board_for(montage: str) -> str:
    from eeg.montages import get_montage

    return get_montage(montage).board


# --------------------------------------------------------------------------- decode
def _reader_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("reading files")
    g.add_argument(
        "--board", default=None, help="BrainFlow board of .csv files (default CYTON_DAISY_BOARD)"
    )
    g.add_argument(
        "--unit", default=None, help="signal unit when the file does not declare it (XDF, OpenViBE)"
    )
    g.add_argument(
        "--markers",
        type=Path,
        default=None,
        help="marker code table (.json/.tsv) for numeric markers",
    )


BAND_DEFAULT = (0.5, 40.0)


def _float_pair(option: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} takes numbers, got {text!r}") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise argparse.ArgumentTypeError(f"{option} takes finite numbers, got {text!r}")
        return value

    return parse


def _grid(option: str):
    def parse(text: str) -> tuple[float, ...]:
        if text.strip().lower() in ("", "none"):
            return ()
        try:
            values = tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{option} takes comma-separated numbers (or 'none'), got {text!r}"
            ) from None
        if any(not (v > 0 and v < float("inf")) for v in values):
            raise argparse.ArgumentTypeError(
                f"{option} values must be finite and > 0, got {text!r}"
            )
        return values

    return parse


def _decoder_args(p: argparse.ArgumentParser) -> None:
    pre = p.add_argument_group("preprocessing (defaults: the paper's)")
    pre.add_argument(
        "--band", nargs=2, type=_float_pair("--band"), metavar=("LO", "HI"), default=None,
        help="zero-phase Butterworth band-pass edges, Hz (default 0.5 40); HI must be below "
        "the files' Nyquist frequency",
    )  # fmt: skip
    pre.add_argument(
        "--window", nargs=2, type=_float_pair("--window"), metavar=("T0", "T1"), default=None,
        help="epoch window, seconds relative to each event (default 0 0.8)",
    )  # fmt: skip
    pre.add_argument(
        "--baseline", nargs="+", metavar="T", default=None,
        help="baseline interval T0 T1 (s, relative to the event) whose mean is subtracted, or "
        "'none' for no baseline correction (default -0.2 0)",
    )  # fmt: skip
    pre.add_argument(
        "--channels", default=None, metavar="NAMES",
        help="comma-separated channels to keep, e.g. Fz,FCz,Cz (default: every EEG channel)",
    )  # fmt: skip
    g = p.add_argument_group("decoder (defaults: Algorithm 1 of the paper)")
    g.add_argument(
        "--classifier", choices=["paper", "lr"], default=None,
        help="paper: Algorithm 1's elastic net and threshold (default); lr: logistic regression "
        "on the same tangent-space features, standardised",
    )  # fmt: skip
    g.add_argument("--nfilter", type=int, default=None, help="xDAWN filters per class (default 4)")
    g.add_argument(
        "--ts-metric", choices=["logeuclid", "riemann"], default=None, dest="ts_metric",
        help="metric of the tangent space (default logeuclid, the paper's; riemann is "
        "pyRiemann's default)",
    )  # fmt: skip
    g.add_argument(
        "--nelec", type=int, default=None,
        help="virtual electrodes kept by the electrode selection (default 8; no selection when "
        "it is at least 4 x nfilter)",
    )  # fmt: skip
    g.add_argument(
        "--alpha", type=float, default=None,
        help="paper: elastic-net strength, fixed (default: chosen from --alpha-grid by a 3-fold "
        "CV inside the training epochs)",
    )  # fmt: skip
    g.add_argument(
        "--alpha-grid", type=_grid("--alpha-grid"), default=None, metavar="VALUES",
        help="paper: comma-separated candidate strengths for that inner CV (default "
        "0.0001,0.001,0.01)",
    )  # fmt: skip
    g.add_argument(
        "--C", type=float, default=None, dest="C",
        help="lr: inverse regularisation strength, fixed (default: chosen from --C-grid)",
    )  # fmt: skip
    g.add_argument(
        "--C-grid", type=_grid("--C-grid"), default=None, dest="C_grid", metavar="VALUES",
        help="lr: comma-separated candidate C for the inner CV (default 0.1,1,10)",
    )  # fmt: skip


EVENTS_EPILOG = """\
Recordings from other datasets: their own events are used once you say which are errors and
which are correct, e.g. --error-events target --correct-events standard, or BrainVision
--error-events "S 96" --correct-events "S 1*". A code matches an event's description as the
file has it ("Stimulus/S 96"), its name without the BrainVision type ("S 96", spaces
collapsed) or, for a number ("96"), a numeric event (EDF/BDF annotation, stim channel) or a
BrainVision Stimulus "S 96" (not a Response "R 96"); * and ? are glob patterns. List a file's
events with: errp decode events FILE. ErrP Lab recordings (sap/v1 markers) need no mapping.
"""


def _event_args(p: argparse.ArgumentParser, *, test: bool = False) -> None:
    g = p.add_argument_group("events of other datasets (see the end of --help)")
    g.add_argument(
        "--error-events", default=None, metavar="CODES",
        help="comma-separated event codes / patterns labelled error (1)",
    )  # fmt: skip
    g.add_argument(
        "--correct-events", default=None, metavar="CODES",
        help="comma-separated event codes / patterns labelled correct (0)",
    )  # fmt: skip
    g.add_argument(
        "--task", default=None, metavar="NAME",
        help="the task of such recordings, e.g. oddball (default: task-<NAME> of a BIDS-style "
        "file name, else 'custom')",
    )  # fmt: skip
    if test:
        g.add_argument(
            "--test-error-events", default=None, metavar="CODES",
            help="error codes of the --test files, when they differ (default --error-events; "
            "neither: the test files' sap/v1 markers)",
        )  # fmt: skip
        g.add_argument(
            "--test-correct-events", default=None, metavar="CODES",
            help="correct codes of the --test files (default --correct-events)",
        )  # fmt: skip
        g.add_argument(
            "--test-task", default=None, metavar="NAME",
            help="task of the --test files (default: from their file names)",
        )  # fmt: skip


def add_decode_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``decode {cv,zeroshot,fit,apply,events}`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "decode",
        help="decode ErrPs from session files",
        description="ErrP decoding (Algorithm 1 of the paper) of ErrP Lab sessions or of any "
        "dataset's recordings with an event mapping.",
    )
    sub = p.add_subparsers(dest="decode_command", metavar="{cv,zeroshot,fit,apply,events}")
    p.set_defaults(func=_run(_decode_usage(p)))
    fmt = argparse.RawDescriptionHelpFormatter

    cv = sub.add_parser(
        "cv", help="k-fold cross-validation within each file", epilog=EVENTS_EPILOG,
        formatter_class=fmt,
    )  # fmt: skip
    cv.add_argument(
        "files",
        nargs="+",
        type=Path,
        action=_RecordingFiles,
        help="session files (a folder: its BIDS dataset's recordings), each one subject x task",
    )
    cv.add_argument(
        "--folds", type=int, default=10, help="folds of the cross-validation (default 10)"
    )
    cv.add_argument("--seed", type=int, default=0, help="seed of the fold split (default 0)")
    cv.add_argument("--json", action="store_true", help=JSON_HELP)
    cv.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(cv)
    _event_args(cv)
    _decoder_args(cv)
    cv.set_defaults(func=_run(decode_cv_handler))

    zs = sub.add_parser(
        "zeroshot", help="train on some files (one game or task), test on others (another)",
        epilog=EVENTS_EPILOG, formatter_class=fmt,
    )  # fmt: skip
    zs.add_argument(
        "--train",
        nargs="+",
        type=Path,
        action=_RecordingFiles,
        required=True,
        help="session files to train on",
    )
    zs.add_argument(
        "--test", nargs="+", type=Path, action=_RecordingFiles, required=True,
        help="session files to test on (the same subject in another game or task: zero-shot)",
    )  # fmt: skip
    zs.add_argument("--json", action="store_true", help=JSON_HELP)
    zs.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(zs)
    _event_args(zs, test=True)
    _decoder_args(zs)
    zs.set_defaults(func=_run(decode_zeroshot_handler))

    fit = sub.add_parser(
        "fit", help="fit a decoder on files and save it", epilog=EVENTS_EPILOG,
        formatter_class=fmt,
    )  # fmt: skip
    fit.add_argument(
        "files",
        nargs="+",
        type=Path,
        action=_RecordingFiles,
        help="session files (or BIDS dataset folders) to fit on",
    )
    fit.add_argument("--out", type=Path, required=True, help="model file (e.g. s01.errp.npz)")
    fit.add_argument("--json", action="store_true", help=JSON_HELP)
    fit.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(fit)
    _event_args(fit)
    _decoder_args(fit)
    fit.set_defaults(func=_run(decode_fit_handler))

    ap = sub.add_parser(
        "apply",
        help="label the SAPs (or mapped events) of files with a saved decoder",
        description="Decode each epoch with a model from 'errp decode fit', with the model's "
        "own band, window, baseline and channels. Events: the files' sap/v1 markers, else "
        "--error-events/--correct-events, else the model's own event mapping.",
    )
    ap.add_argument("model", type=Path, help="a model file written by 'errp decode fit'")
    ap.add_argument(
        "files", nargs="+", type=Path, action=_RecordingFiles, help="session files to label"
    )
    ap.add_argument("--json", action="store_true", help=JSON_HELP)
    ap.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(ap)
    _event_args(ap)
    ap.set_defaults(func=_run(decode_apply_handler))

    ev = sub.add_parser(
        "events",
        help="list the events of files with their counts (to choose --error-events etc.)",
        description="Each file's events (annotations and stim-channel codes) with how many "
        "times each occurs, its channels and sampling rate. sap/v1 markers are grouped per "
        "game and outcome.",
        epilog=EVENTS_EPILOG,
        formatter_class=fmt,
    )
    ev.add_argument(
        "files",
        nargs="+",
        type=Path,
        action=_RecordingFiles,
        help="recording files or BIDS dataset folders",
    )
    ev.add_argument("--json", action="store_true", help=JSON_HELP)
    _reader_args(ev)
    ev.set_defaults(func=_run(decode_events_handler))
    return p


def _decode_usage(p):
    def usage(args) -> int:
        p.print_usage(sys.stderr)
        sys.stderr.write("errp decode: error: choose one of cv, zeroshot, fit, apply, events\n")
        return 2

    return usage


def _decoder(args):
    from eeg.decoding import DecoderSettings

    kw = {
        k: getattr(args, k)
        for k in (
            "nfilter",
            "nelec",
            "ts_metric",
            "alpha",
            "alpha_grid",
            "classifier",
            "C",
            "C_grid",
        )
        if getattr(args, k, None) is not None
    }
    classifier = kw.get("classifier", "paper")
    wrong = {"paper": ("C", "C_grid"), "lr": ("alpha", "alpha_grid")}[classifier]
    for name in wrong:
        if name in kw:
            option = "--" + name.replace("_", "-")
            raise CLIError(
                f"{option} applies to the other classifier, not --classifier {classifier}"
            )
    if "alpha" in kw and "alpha_grid" not in kw:
        kw["alpha_grid"] = ()  # a strength given is used as it is, not chosen among others
    if "C" in kw and "C_grid" not in kw:
        kw["C_grid"] = ()
    if "alpha" in kw and kw.get("alpha_grid"):
        raise CLIError("give --alpha (fixed) or --alpha-grid (chosen by inner CV), not both")
    if "C" in kw and kw.get("C_grid"):
        raise CLIError("give --C (fixed) or --C-grid (chosen by inner CV), not both")
    try:
        return DecoderSettings(**kw).make()
    except (TypeError, ValueError) as exc:
        # the longest setting name the message starts with ("C_grid ..." is --C-grid, not --C)
        names = sorted((k for k in kw if str(exc).startswith(k)), key=len, reverse=True)
        option = f"--{names[0].replace('_', '-')}" if names else "decoder settings"
        raise CLIError(f"{option}: {exc}") from None


def _preprocessing(args):
    """The PreprocessingSettings of --band / --window / --baseline (paper's by default)."""
    from eeg.preprocessing import PreprocessingError, PreprocessingSettings

    kw = {}
    if args.band is not None:
        lo, hi = args.band
        if not 0 < lo < hi:
            raise CLIError(f"--band: need 0 < LO < HI (Hz), got {lo:g} {hi:g}")
        kw["l_freq"], kw["h_freq"] = lo, hi
    if args.window is not None:
        t0, t1 = args.window
        if not t0 < t1:
            raise CLIError(f"--window: need T0 < T1 (s), got {t0:g} {t1:g}")
        kw["tmin"], kw["tmax"] = t0, t1
    if args.baseline is not None:
        values = args.baseline
        if len(values) == 1 and values[0].lower() == "none":
            kw["baseline"] = None
        else:
            try:
                b = [float(v) for v in values]
            except ValueError:
                b = []
            if len(b) != 2 or not all(abs(v) < float("inf") for v in b) or not b[0] < b[1]:
                raise CLIError(
                    f"--baseline: give T0 T1 with T0 < T1 (s), or 'none'; got {' '.join(values)}"
                )
            kw["baseline"] = (b[0], b[1])
    try:
        return PreprocessingSettings(**kw)
    except PreprocessingError as exc:
        raise CLIError(f"preprocessing: {exc}") from None


def _channels(args) -> list[str] | None:
    text = getattr(args, "channels", None)
    if text is None:
        return None
    names = [c.strip() for c in text.split(",") if c.strip()]
    if not names:
        raise CLIError("--channels: no channel name given")
    dup = sorted({c for c in names if names.count(c) > 1})
    if dup:
        raise CLIError(f"--channels: {', '.join(dup)} given twice")
    return names


def _mapping(error: str | None, correct: str | None, *, prefix: str = ""):
    """The EventMapping of --error-events / --correct-events, None when neither is given."""
    from eeg.events import EventMapping

    if error is None and correct is None:
        return None
    if error is None or correct is None:
        missing = f"--{prefix}error-events" if error is None else f"--{prefix}correct-events"
        given = f"--{prefix}correct-events" if error is None else f"--{prefix}error-events"
        raise CLIError(f"{given} needs {missing} too (which events are the other class)")
    try:
        mapping = EventMapping.parse(error, correct)
    except ValueError as exc:
        raise CLIError(str(exc).replace("--", f"--{prefix}", 1) if prefix else str(exc)) from None
    return mapping


def _task(text: str | None, option: str = "--task") -> str | None:
    from eeg.events import check_task

    if text is None:
        return None
    try:
        return check_task(text)
    except ValueError as exc:
        raise CLIError(f"{option}: {exc}") from None


class _RecordingFiles(argparse.Action):
    """Recording files as given; a folder stands for the recordings of the BIDS dataset in it
    (:func:`eeg.io.bids_dataset.bids_recordings`, each with its events and channels)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from eeg.io import RecordingError
        from eeg.io.bids_dataset import bids_recordings

        files: list[Path] = []
        for value in values:
            if not value.is_dir():
                files.append(value)
                continue
            try:
                files += bids_recordings(value)
            except RecordingError as exc:
                raise argparse.ArgumentError(self, str(exc)) from None
        setattr(namespace, self.dest, files)


def _read(path: Path, args):
    """Read one file with the reader options of the command line."""
    from eeg.io import read_recording
    from eeg.io.suffixes import READ_SUFFIXES, csv_dialect, recording_suffix

    fmt = READ_SUFFIXES.get(recording_suffix(path))
    kind = csv_dialect(path) if fmt == "csv" and path.is_file() else fmt
    # the reader options each kind takes (an OpenViBE CSV or XDF its unit, a BrainFlow CSV
    # its board; those with numeric codes their marker table)
    options = {"openvibe": ("unit", "markers"), "brainflow": ("board", "markers"),
               "xdf": ("unit", "markers")}.get(kind, ())  # fmt: skip
    kw = {name: getattr(args, name) for name in options if getattr(args, name, None)}
    return read_recording(path, **kw)


def _load(path: Path, args, *, settings=None, channels=None, mapping=None, task=None,
          fallback_mapping=None):  # fmt: skip
    """Read one file into an EpochSet (labels known), with a clear error.

    ``mapping``: label the file's own events (else its sap/v1 markers; a file without any
    falls back to ``fallback_mapping``, e.g. a model's, or fails naming its events).
    """
    from eeg.events import event_counts, format_event_counts
    from eeg.io.base import saps_from_raw
    from eeg.preprocessing import (
        PreprocessingError,
        PreprocessingSettings,
        epochs_from_events,
        epochs_from_raw,
    )

    settings = settings or PreprocessingSettings()
    raw = _read(path, args)
    nyquist = float(raw.info["sfreq"]) / 2
    if settings.h_freq >= nyquist:
        raise CLIError(
            f"{path}: --band HI {settings.h_freq:g} Hz must be below the Nyquist frequency "
            f"({nyquist:g} Hz at {float(raw.info['sfreq']):g} Hz sampling)"
        )
    picks = channels if channels is not None else "eeg"
    if mapping is None and fallback_mapping is not None and not saps_from_raw(raw):
        mapping = fallback_mapping
    try:
        if mapping is not None:
            ep = epochs_from_events(
                raw, mapping, settings, picks=picks, task=task, source=str(path)
            )
        else:
            ep = epochs_from_raw(raw, settings, picks=picks)
    except PreprocessingError as exc:
        option = "--channels: " if "channel" in str(exc) else ""
        raise CLIError(f"{path}: {option}{exc}") from None
    ep.source = str(path)
    if len(ep) == 0 and mapping is None:
        if not saps_from_raw(raw):
            raise CLIError(
                f"{path}: no ErrP Lab sap/v1 marker; say which of its events are errors and "
                f"which are correct with --error-events CODES --correct-events CODES (its "
                f"events: {format_event_counts(event_counts(raw), limit=12)}; all of them: "
                f"errp decode events {path})"
            )
        raise CLIError(f"{path}: no SAP marker with a complete epoch")
    return ep


def _labelled(ep, path):
    known = ep.subset(ep.y >= 0)
    if len(known) == 0 or len(set(known.y.tolist())) < 2:
        raise CLIError(f"{path}: needs both correct and erroneous SAPs with known outcomes (has "
                       f"{int((known.y == 1).sum())} errors, {int((known.y == 0).sum())} correct)")  # fmt: skip
    return known


def _concat(eps, what: str):
    from eeg.preprocessing import EpochSetMismatch, pool_epoch_sets

    try:
        return pool_epoch_sets(eps)
    except EpochSetMismatch as error:
        raise CLIError(
            f"{error.other.source}: channels / sampling rate differ from {error.first.source} "
            f"({what} files must match)"
        ) from None


def _settings_payload(decoder, settings, channels, mapping, **more) -> dict:
    """The decoder's settings as they go into --json output and model files."""
    return {
        "decoder": decoder.get_settings().to_dict(),
        "preprocessing": settings.to_dict(),
        "channels": channels,
        "events": mapping.to_dict() if mapping is not None else None,
        **more,
    }


def decode_cv_handler(args) -> int:
    """Handler of ``errp decode cv``."""
    from eeg.evaluation import cross_validate

    if args.folds < 2:
        raise CLIError("--folds must be at least 2")
    decoder = _decoder(args)
    settings, channels = _preprocessing(args), _channels(args)
    mapping = _mapping(args.error_events, args.correct_events)
    task = _task(args.task)
    if task is not None and mapping is None:
        raise CLIError("--task names recordings decoded with --error-events/--correct-events")
    results = []
    for path in _progress(args.files, desc="cv", total=len(args.files), quiet=args.quiet):
        ep = _labelled(_load(path, args, settings=settings, channels=channels, mapping=mapping, task=task), path)  # fmt: skip
        counts = [int((ep.y == 1).sum()), int((ep.y == 0).sum())]
        if min(counts) < args.folds:
            raise CLIError(
                f"{path}: {min(counts)} epochs in the smaller class, fewer than --folds {args.folds}"
            )
        r = cross_validate(ep.X, ep.y, n_splits=args.folds, seed=args.seed, decoder=decoder)
        keys = ("auc", "auc_pooled", "sensitivity", "specificity", "fold_auc", "n_epochs", "n_errors")  # fmt: skip
        results.append({"file": str(path), "tasks": ep.tasks, **{k: r[k] for k in keys}})
    lines = [f"{'file':<60} {'AUC':>6} {'sens':>6} {'spec':>6} {'n':>5} {'err':>4}"]
    lines += [
        f"{r['file']:<60} {r['auc']:6.3f} {r['sensitivity']:6.3f} {r['specificity']:6.3f} {r['n_epochs']:5d} {r['n_errors']:4d}"
        for r in results
    ]
    payload = {
        "folds": args.folds,
        "seed": args.seed,
        **_settings_payload(decoder, settings, channels, mapping),
        "results": results,
    }
    _emit(args, payload, "\n".join(lines))
    return 0


def decode_zeroshot_handler(args) -> int:
    """Handler of ``errp decode zeroshot``."""
    from sklearn.metrics import roc_auc_score

    decoder = _decoder(args)
    settings, channels = _preprocessing(args), _channels(args)
    mapping = _mapping(args.error_events, args.correct_events)
    test_mapping = _mapping(args.test_error_events, args.test_correct_events, prefix="test-")
    test_mapping = test_mapping if test_mapping is not None else mapping
    task, test_task = _task(args.task), _task(args.test_task, "--test-task")
    if task is not None and mapping is None:
        raise CLIError("--task names recordings decoded with --error-events/--correct-events")
    if test_task is not None and test_mapping is None:
        raise CLIError("--test-task names recordings decoded with --test-error-events/--test-correct-events")  # fmt: skip
    train = _concat(
        [
            _labelled(_load(p, args, settings=settings, channels=channels, mapping=mapping, task=task), p)
            for p in _progress(args.train, desc="train files", quiet=args.quiet)
        ],
        "train",
    )  # fmt: skip
    model = decoder.fit(train.X, train.y)
    results = []
    for path in _progress(args.test, desc="test", total=len(args.test), quiet=args.quiet):
        ep = _labelled(_load(path, args, settings=settings, channels=channels, mapping=test_mapping, task=test_task), path)  # fmt: skip
        if ep.ch_names != train.ch_names or ep.sfreq != train.sfreq:
            raise CLIError(
                f"{path}: channels / sampling rate differ from the training files "
                f"({len(ep.ch_names)} channels at {ep.sfreq:g} Hz, trained on "
                f"{len(train.ch_names)} at {train.sfreq:g} Hz; --channels picks common ones)"
            )
        d = model.decision_function(ep.X)
        pred = (d > 0).astype(int)
        results.append({
            "file": str(path),
            "tasks": ep.tasks,
            "auc": float(roc_auc_score(ep.y, d)),
            "sensitivity": float((pred[ep.y == 1] == 1).mean()),
            "specificity": float((pred[ep.y == 0] == 0).mean()),
            "n_epochs": len(ep),
            "n_errors": int(ep.y.sum()),
        })  # fmt: skip
    lines = [
        f"trained on {len(train)} epochs from {len(args.train)} file(s) ({', '.join(train.tasks)})",
        f"{'test file':<60} {'AUC':>6} {'sens':>6} {'spec':>6}",
    ]
    lines += [
        f"{r['file']:<60} {r['auc']:6.3f} {r['sensitivity']:6.3f} {r['specificity']:6.3f}"
        for r in results
    ]
    payload = {
        "train": [str(p) for p in args.train],
        "train_tasks": train.tasks,
        "n_train_epochs": len(train),
        **_settings_payload(decoder, settings, channels, mapping,
                            test_events=test_mapping.to_dict() if test_mapping else None),
        "results": results,
    }  # fmt: skip
    _emit(args, payload, "\n".join(lines))
    return 0


def decode_fit_handler(args) -> int:
    """Handler of ``errp decode fit``."""
    from eeg.models import save_model

    decoder = _decoder(args)
    settings, channels = _preprocessing(args), _channels(args)
    mapping = _mapping(args.error_events, args.correct_events)
    task = _task(args.task)
    if task is not None and mapping is None:
        raise CLIError("--task names recordings decoded with --error-events/--correct-events")
    eps = [
        _labelled(_load(p, args, settings=settings, channels=channels, mapping=mapping, task=task), p)
        for p in _progress(args.files, desc="files", quiet=args.quiet)
    ]  # fmt: skip
    train = _concat(eps, "training")
    model = decoder.fit(train.X, train.y)
    games = sorted({s.game for s in train.saps})
    tasks = sorted({t for e in eps for t in e.tasks})
    provenance = {
        "files": [str(p) for p in args.files],
        "games": games,
        "tasks": tasks,
        "n_epochs": len(train),
        "n_errors": int(train.y.sum()),
        "events": mapping.to_dict() if mapping is not None else None,
        "labels": (
            "the recordings' own events: 1 = --error-events, 0 = --correct-events"
            if mapping is not None
            else "oracle outcomes of the SAP markers (1 = commission/omission, 0 = correct)"
        ),
    }
    path = save_model(args.out, model, ch_names=train.ch_names, sfreq=train.sfreq,
                      preprocessing=settings.to_dict(), provenance=provenance)  # fmt: skip
    payload = {
        "model": str(path),
        **provenance,
        **_settings_payload(decoder, settings, channels, mapping),
        "threshold": model.threshold_,
    }
    _emit(args, payload,
          f"saved {path} ({len(train)} epochs, {provenance['n_errors']} errors, "
          f"{'games' if games else 'tasks'} {', '.join(games or tasks)})")  # fmt: skip
    return 0


def decode_apply_handler(args) -> int:
    """Handler of ``errp decode apply``: per SAP (event) decision, label and probability."""
    from sklearn.metrics import roc_auc_score

    from eeg.events import EventMapping
    from eeg.markers import format_marker
    from eeg.models import load_model, model_preprocessing

    model = load_model(args.model)
    meta = model.metadata_
    mapping = _mapping(args.error_events, args.correct_events)
    task = _task(args.task)
    stored = (meta.get("provenance") or {}).get("events")
    try:
        fallback = EventMapping.from_dict(stored) if stored else None
    except ValueError as exc:
        raise CLIError(f"{args.model}: malformed event mapping ({exc})") from None
    settings = model_preprocessing(model)
    out = []
    for path in _progress(args.files, desc="apply", total=len(args.files), quiet=args.quiet):
        ep = _load(path, args, settings=settings, channels=meta.get("ch_names"), mapping=mapping,
                   task=task, fallback_mapping=fallback)  # fmt: skip
        if meta.get("ch_names") and ep.ch_names != meta["ch_names"]:
            raise CLIError(
                f"{path}: channels {ep.ch_names} differ from the model's {meta['ch_names']}"
            )
        if meta.get("sfreq") and abs(ep.sfreq - meta["sfreq"]) > 1e-6:
            raise CLIError(f"{path}: {ep.sfreq} Hz, the model was trained at {meta['sfreq']} Hz")
        d = model.decision_function(ep.X)
        proba = model.predict_proba(ep.X)[:, 1]
        if ep.events is not None:
            rows = [{"event": e.description, "onset": e.onset, "decision": float(v), "errp": int(v > 0),
                     "p_errp": float(p), "label": e.label} for e, v, p in zip(ep.events, d, proba, strict=True)]  # fmt: skip
        else:
            rows = [{"marker": format_marker(s), "onset": s.onset, "decision": float(v), "errp": int(v > 0),
                     "p_errp": float(p), "outcome": s.outcome} for s, v, p in zip(ep.saps, d, proba, strict=True)]  # fmt: skip
        known = ep.y >= 0
        auc = (
            float(roc_auc_score(ep.y[known], d[known]))
            if len(set(ep.y[known].tolist())) == 2
            else None
        )
        out.append(
            {
                "file": str(path),
                "tasks": ep.tasks,
                "n_saps": len(rows),
                "n_errp": int((d > 0).sum()),
                "auc_vs_oracle": auc,
                "saps": rows,
            }
        )
    lines = [
        f"{r['file']}: {r['n_errp']} of {r['n_saps']} {'SAPs' if r['saps'] and 'marker' in r['saps'][0] else 'epochs'} decoded as ErrP"
        + (f", AUC vs labels {r['auc_vs_oracle']:.3f}" if r["auc_vs_oracle"] is not None else "")
        for r in out
    ]
    _emit(args, {"model": str(args.model), "results": out}, "\n".join(lines))
    return 0


def decode_events_handler(args) -> int:
    """Handler of ``errp decode events``: each file's events with their counts."""
    import mne

    from eeg.events import event_counts

    out = []
    for path in args.files:
        raw = _read(path, args)
        counts = event_counts(raw)
        out.append({
            "file": str(path),
            "sfreq": float(raw.info["sfreq"]),
            "duration_s": raw.n_times / float(raw.info["sfreq"]),
            "eeg_channels": [raw.ch_names[i] for i in mne.pick_types(raw.info, eeg=True, exclude=[])],
            "events": [{"event": k, "count": n} for k, n in counts.items()],
            "has_sap_markers": any(k.startswith("sap/") for k in counts),
        })  # fmt: skip
    lines = []
    for r in out:
        lines.append(f"{r['file']}: {len(r['eeg_channels'])} EEG channels at {r['sfreq']:g} Hz, "
                     f"{r['duration_s']:.1f} s")  # fmt: skip
        lines.append(f"  {'count':>6}  event")
        lines += [f"  {e['count']:6d}  {e['event']}" for e in r["events"]] or ["  (no events)"]
        if r["has_sap_markers"]:
            lines.append("  ErrP Lab sap/v1 markers: decodable as they are (no mapping needed)")
    _emit(args, {"files": out}, "\n".join(lines))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m eeg.cli``) until the lead wires ``errp``."""
    parser = argparse.ArgumentParser(prog="errp")
    sub = parser.add_subparsers(dest="command", required=True)
    add_simulate_parser(sub)
    add_decode_parser(sub)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
