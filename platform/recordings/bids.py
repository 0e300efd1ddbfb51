"""Export sessions as an EEG-BIDS dataset with MNE-BIDS (for OpenNeuro or any BIDS tool)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from django.conf import settings

from recordings.models import Recording


def bids_subject_labels(codes) -> dict[str, str]:
    """A BIDS subject label per subject code (:func:`eeg.bids.subject_labels`): letters and
    digits only, never one folder for two people, not even on a case-insensitive file
    system (``S07`` / ``s07``) or when a code looks like another's hashed label."""
    from eeg.bids import subject_labels

    return subject_labels(codes)


def export_bids_zip(recordings: list[Recording]) -> Path:
    """Write the recordings as a BIDS dataset and zip it; returns the zip's path.

    Through :mod:`eeg.bids` (the writer of ``errp simulate --format bids`` too). Subjects
    keep their pseudonymous codes (letters and digits only, as BIDS requires:
    :func:`bids_subject_labels`, listed in ``sourcedata/errp-lab.json``); the game is the
    BIDS task (``task-maze``); several sessions of one subject and game become runs.
    ``events.tsv`` has the outcome as ``trial_type`` with stable ``value`` codes and the SAP
    fields as described columns. The power-line frequency and the EEG reference are the
    settings ``RECORDINGS_LINE_FREQ_HZ`` and ``RECORDINGS_EEG_REFERENCE`` (``n/a`` when
    unset, never guessed). The zip is alone in a fresh temporary folder: the caller deletes
    that folder (:func:`discard`) once the zip is open.
    """
    import mne

    from core import media
    from eeg.bids import finish_dataset, write_bids_recording

    workdir = Path(tempfile.mkdtemp(prefix="bids-", dir=settings.FILE_UPLOAD_TEMP_DIR))
    root = workdir / "errp-lab-bids"
    runs: dict[tuple[str, str], int] = {}
    labels = bids_subject_labels(r.subject.code for r in recordings)
    files = {}

    def task_of(recording) -> str:  # the game, or a dataset's task as a BIDS label
        return recording.game or "".join(c for c in recording.task_name if c.isalnum()) or "custom"

    for recording in sorted(recordings, key=lambda r: (r.subject.code, task_of(r), r.pk)):
        subject = labels[recording.subject.code]
        key = (subject, task_of(recording))
        runs[key] = runs.get(key, 0) + 1
        with media.local_copy(recording.normalised.name) as path:  # a download on S3
            raw = mne.io.read_raw_fif(path, verbose="error")
            written = write_bids_recording(
                raw, root, subject=subject, task=key[1], run=runs[key],
                line_freq=settings.RECORDINGS_LINE_FREQ_HZ,
                reference=settings.RECORDINGS_EEG_REFERENCE,
            )  # fmt: skip
        files[str(written.fpath.relative_to(root))] = recording.pk
    finish_dataset(
        root,
        name="ErrP Lab export",
        readme="EEG of observers watching an agent play grid games (ErrP Lab). Each "
        "events.tsv row is one action of the agent: trial_type is the oracle's outcome, the "
        "other columns the state-action pair (described in events.json).\n",
        source_metadata={
            "recordings": [r.pk for r in recordings],
            "subjects": {code: f"sub-{label}" for code, label in labels.items()},
            "files": files,
        },
    )
    archive = shutil.make_archive(
        str(workdir / "errp-lab-bids"), "zip", root_dir=workdir, base_dir="errp-lab-bids"
    )
    shutil.rmtree(root)
    return Path(archive)


def discard(archive: Path) -> None:
    """Delete the temporary folder of an export (an open handle on the zip keeps reading)."""
    shutil.rmtree(archive.parent, ignore_errors=True)
