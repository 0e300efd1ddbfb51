"""Export sessions as an EEG-BIDS dataset with MNE-BIDS (for OpenNeuro or any BIDS tool)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from django.conf import settings

from recordings.models import Recording


def export_bids_zip(recordings: list[Recording]) -> Path:
    """Write the recordings as a BIDS dataset and zip it; returns the zip's path.

    Subjects keep their pseudonymous codes (letters and digits only, as BIDS requires); the
    game is the BIDS task (``task-maze``); several sessions of one subject and game become
    runs. Each SAP annotation becomes an event in ``*_events.tsv`` with its marker text.
    """
    import mne
    from mne_bids import BIDSPath, make_dataset_description, write_raw_bids

    from core import media

    workdir = Path(tempfile.mkdtemp(prefix="bids-", dir=settings.FILE_UPLOAD_TEMP_DIR))
    root = workdir / "errp-lab-bids"
    runs: dict[tuple[str, str], int] = {}
    for recording in sorted(recordings, key=lambda r: (r.subject.code, r.game, r.pk)):
        subject = "".join(ch for ch in recording.subject.code if ch.isalnum())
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
    (root / "errp-lab.json").write_text(json.dumps({"recordings": [r.pk for r in recordings]}))
    archive = shutil.make_archive(
        str(workdir / "errp-lab-bids"), "zip", root_dir=workdir, base_dir="errp-lab-bids"
    )
    shutil.rmtree(root)
    return Path(archive)
