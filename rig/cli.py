"""``errp upload`` (and, with the rig issue, ``errp rig``)."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys

logger = logging.getLogger(__name__)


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
