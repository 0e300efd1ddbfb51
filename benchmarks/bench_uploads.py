"""Upload + validation time of a 15-minute 16-channel session, per file format.

For each format the session is written once, then stored through the same service the rig
API uses (``recordings.services.recording_upload``: hash, read with the format's reader,
validate, write the normalised FIF, channel quality and the error-minus-correct average, one
database row). Beside it, in the same run, the reference: reading the same file with MNE's
plain reader and hashing it (the least any upload must do).

    .venv/bin/python benchmarks/bench_uploads.py [--quick] [--repeats N]

Writes ``benchmarks/results/uploads.json``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import statistics
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from errp.paths import put_on_path

REPO = Path(__file__).resolve().parents[1]
put_on_path()  # the Django apps (platform/) importable
logger = logging.getLogger("bench_uploads")


def setup_django(var_dir: Path) -> None:
    """Django on a fresh SQLite database under ``var_dir`` (shared with
    ``bench_upload_memory.py``)."""
    os.environ["ERRP_VAR_DIR"] = str(var_dir)
    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")
    os.environ.pop("DATABASE_URL", None)
    import django
    from django.core.management import call_command

    django.setup()
    call_command("migrate", verbosity=0)


def write_formats(raw, folder: Path) -> dict[str, tuple[Path, Path | None, str]]:
    """``raw`` in each upload format: format -> (file to upload, marker side-car or None, MNE
    reader for the reference). BrainVision goes as a ZIP of its header and the partners the
    table of recording files names (``rig.upload.partner_files``). Shared with
    ``bench_upload_memory.py``."""
    from eeg.io import (
        write_brainflow_csv,
        write_brainvision,
        write_edf,
        write_fif,
        write_openvibe_csv,
    )
    from rig.upload import partner_files

    out = {"fif": (Path(write_fif(folder / "session_raw.fif", raw)), None, "fif")}
    out["edf"] = (Path(write_edf(folder / "session.edf", raw)), None, "edf")
    header = write_brainvision(folder / "session.vhdr", raw)
    archive = folder / "session.zip"
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for member in (header, *partner_files(header)):
            zf.write(member, member.name)
    out["brainvision-zip"] = (archive, None, "brainvision")
    csv, table = write_brainflow_csv(folder / "brainflow.csv", raw)
    out["brainflow-csv"] = (Path(csv), Path(table), "csv")
    written = write_openvibe_csv(folder / "openvibe.csv", raw)
    ov, ov_table = written if isinstance(written, tuple) else (written, None)
    out["openvibe-csv"] = (Path(ov), Path(ov_table) if ov_table else None, "csv")
    return out


def _reference(path: Path, kind: str, folder: Path) -> float:
    """Seconds to hash the file and read it plainly: MNE's reader, or a CSV parse (no checks)."""
    import mne
    import numpy as np

    started = time.perf_counter()
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    if kind == "fif":
        mne.io.read_raw_fif(path, preload=True, verbose="error")
    elif kind == "edf":
        mne.io.read_raw_edf(path, preload=True, verbose="error")
    elif kind == "brainvision":
        mne.io.read_raw_brainvision(folder / "session.vhdr", preload=True, verbose="error")
    else:  # a plain parse of every row: what any CSV upload must at least do
        import csv

        delimiter = "\t" if path.name == "brainflow.csv" else ","
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle, delimiter=delimiter))
        np.array([[float(v) for v in row[:17] if v] for row in rows[1:] if row], dtype=object)
    return time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="a 3-minute session, one repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--out", type=Path, default=REPO / "benchmarks" / "results" / "uploads.json"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    minutes = 3 if args.quick else 15
    repeats = 1 if args.quick else args.repeats

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        setup_django(tmp / "var")
        from django.core.files.uploadedfile import SimpleUploadedFile

        from eeg.simulate import cohort, simulate_session
        from recordings.models import Recording
        from recordings.services import recording_upload

        n_actions = int((minutes * 60 - 10) / 1.5)
        raw = simulate_session(cohort(5)[0], "maze", n_actions, montage="cyton_daisy", seed=1)
        files = write_formats(raw, tmp)
        # Warm-up (imports, filter design caches), not timed.
        fif = files["fif"][0]
        recording_upload(
            upload=SimpleUploadedFile(fif.name, fif.read_bytes()), subject_code="S01", game="maze"
        )
        results = {}
        for name, (path, table, kind) in files.items():
            upload_s, reference_s = [], []
            for _ in range(repeats):
                Recording.objects.all().delete()
                upload = SimpleUploadedFile(path.name, path.read_bytes())
                marker_table = SimpleUploadedFile(table.name, table.read_bytes()) if table else None
                started = time.perf_counter()
                recording_upload(
                    upload=upload, subject_code="S01", game="maze", marker_table=marker_table
                )
                upload_s.append(time.perf_counter() - started)
                reference_s.append(_reference(path, kind, tmp))
            results[name] = {
                "size_mb": round(path.stat().st_size / 1e6, 2),
                "upload_validate_s": round(statistics.median(upload_s), 3),
                "reference_read_hash_s": round(statistics.median(reference_s), 3),
                "ratio": round(statistics.median(upload_s) / statistics.median(reference_s), 2),
            }
            logger.info(
                "%-16s %6.1f MB  upload+validate %6.2f s   reference read+hash %6.2f s",
                name,
                results[name]["size_mb"],
                results[name]["upload_validate_s"],
                results[name]["reference_read_hash_s"],
            )
    report = {
        "benchmark": "uploads",
        "session": {"minutes": minutes, "channels": 16, "sfreq": 125, "actions": n_actions},
        "repeats": repeats,
        "formats": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
