"""Export sessions as an EEG-BIDS dataset with MNE-BIDS (for OpenNeuro or any BIDS tool)."""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from pathlib import Path

from django.conf import settings

from recordings.models import Recording


def bids_subject_labels(codes) -> dict[str, str]:
    """A BIDS subject label per subject code: its letters and digits (BIDS allows no more),
    made distinct where two codes would collide (``S01`` and ``S-01``): a code that is a
    valid label keeps it, the other gets a short hash of its code appended, so two people
    are never merged."""
    labels: dict[str, str] = {}
    taken: set[str] = set()

    def plain(code: str) -> str:
        return "".join(ch for ch in code if ch.isascii() and ch.isalnum()) or "x"

    # codes that are valid labels as they are keep them; the others come second
    for code in sorted(set(codes), key=lambda c: (plain(c) != c, c)):
        label = plain(code)
        if label in taken:
            label += hashlib.sha256(code.encode()).hexdigest()[:6]
        taken.add(label)
        labels[code] = label
    return labels


def export_bids_zip(recordings: list[Recording]) -> Path:
    """Write the recordings as a BIDS dataset and zip it; returns the zip's path.

    Subjects keep their pseudonymous codes (letters and digits only, as BIDS requires:
    :func:`bids_subject_labels`, listed in ``errp-lab.json``); the game is the BIDS task
    (``task-maze``); several sessions of one subject and game become runs. Each SAP
    annotation becomes an event in ``*_events.tsv`` with its marker text. The zip is alone in
    a fresh temporary folder: the caller deletes that folder (:func:`discard`) once the zip
    is open.
    """
    import mne
    from mne_bids import BIDSPath, make_dataset_description, write_raw_bids

    from core import media

    workdir = Path(tempfile.mkdtemp(prefix="bids-", dir=settings.FILE_UPLOAD_TEMP_DIR))
    root = workdir / "errp-lab-bids"
    runs: dict[tuple[str, str], int] = {}
    labels = bids_subject_labels(r.subject.code for r in recordings)
    for recording in sorted(recordings, key=lambda r: (r.subject.code, r.game, r.pk)):
        subject = labels[recording.subject.code]
        key = (subject, recording.game)
        runs[key] = runs.get(key, 0) + 1
        bids_path = BIDSPath(
            subject=subject, task=recording.game, run=runs[key], datatype="eeg", root=root
        )
        with media.local_copy(recording.normalised.name) as path:  # a download on S3
            raw = mne.io.read_raw_fif(path, verbose="error")
            raw.info["line_freq"] = raw.info.get("line_freq") or 50.0
            write_raw_bids(
                raw, bids_path, format="EDF", allow_preload=True, overwrite=True, verbose="error"
            )
    make_dataset_description(
        path=root,
        name="ErrP Lab export",
        dataset_type="raw",
        authors=["ErrP Lab"],
        overwrite=True,
        verbose="error",
    )
    (root / "README").write_text(
        "EEG of observers watching an agent play grid games (ErrP Lab). Events carry one "
        "sap/v1 marker per state-action pair; see the ErrP Lab README for the grammar.\n"
    )
    (root / "errp-lab.json").write_text(
        json.dumps(
            {
                "recordings": [r.pk for r in recordings],
                "subjects": {code: f"sub-{label}" for code, label in labels.items()},
            }
        )
    )
    archive = shutil.make_archive(
        str(workdir / "errp-lab-bids"), "zip", root_dir=workdir, base_dir="errp-lab-bids"
    )
    shutil.rmtree(root)
    return Path(archive)


def discard(archive: Path) -> None:
    """Delete the temporary folder of an export (an open handle on the zip keeps reading)."""
    shutil.rmtree(archive.parent, ignore_errors=True)
