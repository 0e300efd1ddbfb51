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


def _decoder_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("decoder")
    g.add_argument("--nfilter", type=int, default=None, help="xDAWN filters per class (default 4)")
    g.add_argument("--nelec", type=int, default=None, help="virtual channels kept (default 8)")
    g.add_argument(
        "--alpha",
        type=float,
        default=None,
        help="elastic-net strength, fixed (default: chosen among 1e-4, 1e-3 and 1e-2 by a "
        "3-fold CV inside the training epochs)",
    )


def add_decode_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``decode {cv,zeroshot,fit,apply}`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "decode",
        help="decode ErrPs from session files",
        description="ErrP decoding (Algorithm 1 of the paper).",
    )
    sub = p.add_subparsers(dest="decode_command", metavar="{cv,zeroshot,fit,apply}")
    p.set_defaults(func=_run(_decode_usage(p)))

    cv = sub.add_parser("cv", help="k-fold cross-validation within each file")
    cv.add_argument("files", nargs="+", type=Path, help="session files, each one subject x game")
    cv.add_argument(
        "--folds", type=int, default=10, help="folds of the cross-validation (default 10)"
    )
    cv.add_argument("--seed", type=int, default=0, help="seed of the fold split (default 0)")
    cv.add_argument("--json", action="store_true", help=JSON_HELP)
    cv.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(cv)
    _decoder_args(cv)
    cv.set_defaults(func=_run(decode_cv_handler))

    zs = sub.add_parser(
        "zeroshot", help="train on some files (one game), test on others (another game)"
    )
    zs.add_argument(
        "--train", nargs="+", type=Path, required=True, help="session files to train on"
    )
    zs.add_argument(
        "--test", nargs="+", type=Path, required=True,
        help="session files to test on (the same subject in another game: zero-shot)",
    )  # fmt: skip
    zs.add_argument("--json", action="store_true", help=JSON_HELP)
    zs.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(zs)
    _decoder_args(zs)
    zs.set_defaults(func=_run(decode_zeroshot_handler))

    fit = sub.add_parser("fit", help="fit a decoder on files and save it")
    fit.add_argument("files", nargs="+", type=Path, help="session files to fit on")
    fit.add_argument("--out", type=Path, required=True, help="model file (e.g. s01.errp.npz)")
    fit.add_argument("--json", action="store_true", help=JSON_HELP)
    fit.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(fit)
    _decoder_args(fit)
    fit.set_defaults(func=_run(decode_fit_handler))

    ap = sub.add_parser("apply", help="label the SAPs of files with a saved decoder")
    ap.add_argument("model", type=Path, help="a model file written by 'errp decode fit'")
    ap.add_argument("files", nargs="+", type=Path, help="session files to label")
    ap.add_argument("--json", action="store_true", help=JSON_HELP)
    ap.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    _reader_args(ap)
    ap.set_defaults(func=_run(decode_apply_handler))
    return p


def _decode_usage(p):
    def usage(args) -> int:
        p.print_usage(sys.stderr)
        sys.stderr.write("errp decode: error: choose one of cv, zeroshot, fit, apply\n")
        return 2

    return usage


def _decoder(args):
    from eeg.decoding import DecoderSettings

    kw = {
        k: getattr(args, k)
        for k in ("nfilter", "nelec", "alpha")
        if getattr(args, k, None) is not None
    }
    if "alpha" in kw:
        kw["alpha_grid"] = ()  # a strength given is used as it is, not chosen among others
    try:
        return DecoderSettings(**kw).make()
    except (TypeError, ValueError) as exc:
        raise CLIError(f"bad decoder settings: {exc}") from None


def _load(path: Path, args):
    """Read one file into an EpochSet (oracle labels known), with a clear error."""
    from eeg.io import read_recording
    from eeg.preprocessing import epochs_from_raw

    kw = {}
    suffix = path.suffix.lower()
    if suffix == ".csv" and path.is_file():
        with open(path, encoding="utf-8", errors="replace") as f:
            is_ov = f.readline().startswith("Time:")
        if is_ov and args.unit:
            kw["unit"] = args.unit
        if not is_ov and args.board:
            kw["board"] = args.board
        if args.markers:
            kw["markers"] = args.markers
    elif suffix == ".xdf":
        if args.unit:
            kw["unit"] = args.unit
        if args.markers:
            kw["markers"] = args.markers
    raw = read_recording(path, **kw)
    ep = epochs_from_raw(raw)
    ep.source = str(path)
    if len(ep) == 0:
        raise CLIError(f"{path}: no SAP marker with a complete epoch")
    return ep


def _labelled(ep, path):
    known = ep.subset(ep.y >= 0)
    if len(known) == 0 or len(set(known.y.tolist())) < 2:
        raise CLIError(f"{path}: needs both correct and erroneous SAPs with known outcomes (has "
                       f"{int((known.y == 1).sum())} errors, {int((known.y == 0).sum())} correct)")  # fmt: skip
    return known


def _concat(eps, what: str):
    import numpy as np

    from eeg.preprocessing import EpochSet

    first = eps[0]
    for ep in eps[1:]:
        if (
            ep.ch_names != first.ch_names
            or ep.sfreq != first.sfreq
            or ep.X.shape[2] != first.X.shape[2]
        ):
            raise CLIError(
                f"{ep.source}: channels / sampling rate differ from {first.source} ({what} files must match)"
            )
    return EpochSet(
        np.concatenate([e.X for e in eps]), np.concatenate([e.y for e in eps]),
        [s for e in eps for s in e.saps], first.times, first.ch_names, first.sfreq, [], ",".join(e.source for e in eps),
    )  # fmt: skip


def _settings_note(model) -> str:
    return ", ".join(f"{k}={v}" for k, v in model.get_params().items())


def decode_cv_handler(args) -> int:
    """Handler of ``errp decode cv``."""
    from eeg.evaluation import cross_validate

    if args.folds < 2:
        raise CLIError("--folds must be at least 2")
    decoder = _decoder(args)
    results = []
    for path in _progress(args.files, desc="cv", total=len(args.files), quiet=args.quiet):
        ep = _labelled(_load(path, args), path)
        counts = [int((ep.y == 1).sum()), int((ep.y == 0).sum())]
        if min(counts) < args.folds:
            raise CLIError(
                f"{path}: {min(counts)} epochs in the smaller class, fewer than --folds {args.folds}"
            )
        r = cross_validate(ep.X, ep.y, n_splits=args.folds, seed=args.seed, decoder=decoder)
        results.append(
            {
                "file": str(path),
                **{
                    k: r[k]
                    for k in (
                        "auc",
                        "auc_pooled",
                        "sensitivity",
                        "specificity",
                        "fold_auc",
                        "n_epochs",
                        "n_errors",
                    )
                },
            }
        )
    lines = [f"{'file':<60} {'AUC':>6} {'sens':>6} {'spec':>6} {'n':>5} {'err':>4}"]
    lines += [
        f"{r['file']:<60} {r['auc']:6.3f} {r['sensitivity']:6.3f} {r['specificity']:6.3f} {r['n_epochs']:5d} {r['n_errors']:4d}"
        for r in results
    ]
    _emit(
        args,
        {"folds": args.folds, "decoder": decoder.get_params(), "results": results},
        "\n".join(lines),
    )
    return 0


def decode_zeroshot_handler(args) -> int:
    """Handler of ``errp decode zeroshot``."""
    from sklearn.metrics import roc_auc_score

    decoder = _decoder(args)
    train = _concat(
        [
            _labelled(_load(p, args), p)
            for p in _progress(args.train, desc="train files", quiet=args.quiet)
        ],
        "train",
    )
    model = decoder.fit(train.X, train.y)
    results = []
    for path in _progress(args.test, desc="test", total=len(args.test), quiet=args.quiet):
        ep = _labelled(_load(path, args), path)
        if ep.ch_names != train.ch_names or ep.sfreq != train.sfreq:
            raise CLIError(f"{path}: channels / sampling rate differ from the training files")
        d = model.decision_function(ep.X)
        pred = (d > 0).astype(int)
        results.append({
            "file": str(path),
            "auc": float(roc_auc_score(ep.y, d)),
            "sensitivity": float((pred[ep.y == 1] == 1).mean()),
            "specificity": float((pred[ep.y == 0] == 0).mean()),
            "n_epochs": len(ep),
            "n_errors": int(ep.y.sum()),
        })  # fmt: skip
    lines = [
        f"trained on {len(train)} epochs from {len(args.train)} file(s)",
        f"{'test file':<60} {'AUC':>6} {'sens':>6} {'spec':>6}",
    ]
    lines += [
        f"{r['file']:<60} {r['auc']:6.3f} {r['sensitivity']:6.3f} {r['specificity']:6.3f}"
        for r in results
    ]
    payload = {
        "train": [str(p) for p in args.train],
        "n_train_epochs": len(train),
        "decoder": decoder.get_params(),
        "results": results,
    }
    _emit(args, payload, "\n".join(lines))
    return 0


def decode_fit_handler(args) -> int:
    """Handler of ``errp decode fit``."""
    from eeg.models import save_model
    from eeg.preprocessing import PreprocessingSettings

    decoder = _decoder(args)
    train = _concat(
        [
            _labelled(_load(p, args), p)
            for p in _progress(args.files, desc="files", quiet=args.quiet)
        ],
        "training",
    )
    model = decoder.fit(train.X, train.y)
    games = sorted({s.game for s in train.saps})
    provenance = {
        "files": [str(p) for p in args.files],
        "games": games,
        "n_epochs": len(train),
        "n_errors": int(train.y.sum()),
        "labels": "oracle outcomes of the SAP markers (1 = commission/omission, 0 = correct)",
    }
    path = save_model(args.out, model, ch_names=train.ch_names, sfreq=train.sfreq,
                      preprocessing=PreprocessingSettings().to_dict(), provenance=provenance)  # fmt: skip
    _emit(args, {"model": str(path), **provenance, "threshold": model.threshold_},
          f"saved {path} ({len(train)} epochs, {provenance['n_errors']} errors, games {', '.join(games)})")  # fmt: skip
    return 0


def decode_apply_handler(args) -> int:
    """Handler of ``errp decode apply``: per SAP decision, label and probability."""
    from sklearn.metrics import roc_auc_score

    from eeg.markers import format_marker
    from eeg.models import load_model

    model = load_model(args.model)
    meta = model.metadata_
    out = []
    for path in _progress(args.files, desc="apply", total=len(args.files), quiet=args.quiet):
        ep = _load(path, args)
        if meta.get("ch_names") and ep.ch_names != meta["ch_names"]:
            raise CLIError(
                f"{path}: channels {ep.ch_names} differ from the model's {meta['ch_names']}"
            )
        if meta.get("sfreq") and abs(ep.sfreq - meta["sfreq"]) > 1e-6:
            raise CLIError(f"{path}: {ep.sfreq} Hz, the model was trained at {meta['sfreq']} Hz")
        d = model.decision_function(ep.X)
        proba = model.predict_proba(ep.X)[:, 1]
        saps = [{"marker": format_marker(s), "onset": s.onset, "decision": float(v), "errp": int(v > 0),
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
                "n_saps": len(saps),
                "n_errp": int((d > 0).sum()),
                "auc_vs_oracle": auc,
                "saps": saps,
            }
        )
    lines = [
        f"{r['file']}: {r['n_errp']} of {r['n_saps']} SAPs decoded as ErrP"
        + (f", AUC vs oracle {r['auc_vs_oracle']:.3f}" if r["auc_vs_oracle"] is not None else "")
        for r in out
    ]
    _emit(args, {"model": str(args.model), "results": out}, "\n".join(lines))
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
