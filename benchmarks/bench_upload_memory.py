"""Peak memory of an upload, per file format, per upload byte: in the web process and in the
confined reader child, beside the upload's size and what the reading library alone costs.

For each format a simulated 16-channel session is written, then stored through the service
the rig API uses (``recordings.services.recording_upload``: the read, the checks and every
figure of the session page happen in the reader child; the web process streams and stores).
Measured:

- ``web_peak_mib``: how far this process's resident memory rose during the upload (its
  high-water mark reset just before, ``/proc/self/clear_refs``);
- ``reader_peak_mib``: how far the reader child's rose over the forkserver it came from
  (the child's own ``ru_maxrss``, in the stored report);
- the reference, in the same run: MNE's (or, for the CSVs, a plain CSV parse's) own read
  of the same file with ``preload=True`` in a forked process, the least any read costs;
- ``stored_per_upload_byte``: what the platform keeps (original + normalised FIF) per byte
  uploaded.

Two hostile uploads follow (refused): a zipped ``.vhdr`` of 14 million short lines and a
4 MB single-line CSV.

    .venv/bin/python benchmarks/bench_upload_memory.py [--minutes M]

Writes ``benchmarks/results/upload_memory.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import zipfile
from pathlib import Path

from errp.paths import put_on_path

REPO = Path(__file__).resolve().parents[1]
put_on_path()  # the Django apps (platform/) importable
from bench_uploads import setup_django, write_formats  # noqa: E402  (a sibling: run as a script)

logger = logging.getLogger("bench_upload_memory")


def _status_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(f"{field}:"):
            return int(line.split()[1])
    return 0


def _reset_peak() -> bool:
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


_REFERENCE = """
import resource, sys, tempfile, zipfile
from pathlib import Path
import mne, numpy as np
path, kind = Path(sys.argv[1]), sys.argv[2]
def status(field):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
def read():
  if kind == "fif":
    return mne.io.read_raw_fif(path, preload=True, verbose="error")
  if kind == "edf":
    return mne.io.read_raw_edf(path, preload=True, verbose="error")
  if kind == "brainvision":
    with tempfile.TemporaryDirectory() as folder, zipfile.ZipFile(path) as archive:
        archive.extractall(folder)
        header = next(Path(folder).glob("*.vhdr"))
        return mne.io.read_raw_brainvision(header, preload=True, verbose="error")
  delimiter = "\\t" if "brainflow" in path.name else ","
  return np.genfromtxt(path, delimiter=delimiter, skip_header=int(delimiter == ","))
read()  # the lazy imports of the first read are not the data's cost
import gc; gc.collect()
Path("/proc/self/clear_refs").write_text("5")
start = status("VmRSS")
data = read()
print(status("VmHWM") - start)
"""


def _reference_peak_mib(path: Path, kind: str) -> float:
    """Peak resident growth of a fresh Python process reading ``path`` with the library
    alone (MNE's reader, or numpy's CSV parser), after its imports."""
    import subprocess

    done = subprocess.run([sys.executable, "-c", _REFERENCE, str(path), kind],
                          capture_output=True, text=True, check=True, timeout=600)  # fmt: skip
    return round(int(done.stdout.split()[-1]) / 1024, 1)


def _hostile(folder: Path) -> dict[str, Path]:
    import numpy as np

    lines = folder / "lines.zip"
    with zipfile.ZipFile(lines, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("session.vhdr", b"Brain Vision Data Exchange Header File Version 1.0\n"
                    + b"a\n" * 14_000_000)  # fmt: skip
        zf.writestr("session.eeg", b"\0" * 1000)
    line = folder / "one_line.csv"
    line.write_bytes(bytes(np.random.default_rng(1).integers(48, 58, 4 * 1024**2, dtype="u1")))
    return {"vhdr of 14M lines (zip)": lines, "4 MB single-line CSV": line}


def _upload(path: Path, table: Path | None):
    from django.core.files.uploadedfile import SimpleUploadedFile

    from recordings.services import UploadRejected, recording_upload

    upload = SimpleUploadedFile(path.name, path.read_bytes())
    marker_table = SimpleUploadedFile(table.name, table.read_bytes()) if table else None
    _reset_peak()
    before = _status_kib("VmRSS")
    try:
        recording = recording_upload(upload=upload, subject_code="S01", game="auto",
                                     marker_table=marker_table)  # fmt: skip
        outcome = "stored"
    except UploadRejected as rejection:
        recording, outcome = None, f"{rejection.status} {rejection.code}"
    web_peak = (_status_kib("VmHWM") - before) / 1024
    return recording, outcome, round(max(web_peak, 0.0), 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--minutes", type=float, default=10.0, help="session length")
    parser.add_argument(
        "--out", type=Path, default=REPO / "benchmarks" / "results" / "upload_memory.json"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    logger.setLevel(logging.INFO)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        setup_django(tmp / "var")
        from eeg.simulate import cohort, simulate_session
        from recordings.models import Recording

        n_actions = int((args.minutes * 60 - 10) / 1.5)
        raw = simulate_session(cohort(5)[0], "maze", n_actions, montage="cyton_daisy", seed=1)
        files = write_formats(raw, tmp)
        _upload(*files["fif"][:2])  # warm-up: the forkserver starts, imports and reads once
        results = {}
        for name, (path, table, kind) in files.items():
            Recording.objects.all().delete()
            recording, outcome, web_peak = _upload(path, table)
            size = path.stat().st_size
            reader_peak = (recording.report.get("read") or {}).get("reader_peak_mib", 0.0)
            results[name] = {
                "upload_mib": round(size / 1024**2, 2),
                "outcome": outcome,
                "web_peak_mib": web_peak,
                "web_peak_per_upload_byte": round(web_peak * 1024**2 / size, 3),
                "reader_peak_mib": reader_peak,
                "reader_peak_per_upload_byte": round(reader_peak * 1024**2 / size, 2),
                "reference_library_read_peak_mib": _reference_peak_mib(path, kind),
                "stored_per_upload_byte": round(recording.stored_bytes / size, 2),
            }
            logger.info("%-16s %7.2f MiB  web +%6.1f MiB  reader +%6.1f MiB (library alone "
                        "+%6.1f)  stored %.2fx", name, size / 1024**2, web_peak, reader_peak,
                        results[name]["reference_library_read_peak_mib"],
                        results[name]["stored_per_upload_byte"])  # fmt: skip
        hostile = {}
        for name, path in _hostile(tmp).items():
            _, outcome, web_peak = _upload(path, None)
            hostile[name] = {"upload_mib": round(path.stat().st_size / 1024**2, 2),
                             "outcome": outcome, "web_peak_mib": web_peak}  # fmt: skip
            logger.info("%-26s %6.2f MiB  %s  web +%.1f MiB", name, path.stat().st_size / 1024**2,
                        outcome, web_peak)  # fmt: skip
    report = {
        "benchmark": "upload_memory",
        "session": {"minutes": args.minutes, "channels": 16, "sfreq": 125, "actions": n_actions},
        "note": "web = this process (the upload's bytes arrive in memory here, as with the "
        "test client; under Daphne they are streamed to disk); reader = the confined child",
        "formats": results,
        "hostile": hostile,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
