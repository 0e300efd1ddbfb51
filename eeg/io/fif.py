"""FIF (MNE's native format): the lossless store of a canonical recording."""

from __future__ import annotations

from pathlib import Path

from eeg.io._common import check_exists, check_no_dropped_annotations, wrap_errors
from eeg.io.base import RecordingError, validate_raw

__all__ = ["read_fif", "write_fif"]


def read_fif(path: str | Path, *, require_markers: bool = False):
    """Read a ``.fif`` recording (volts, annotations as written) and validate it.

    Parameters
    ----------
    path : str or Path
        File name; MNE's convention is to end it in ``_raw.fif`` or ``_eeg.fif``.
    require_markers : bool
        Fail if the recording has no SAP marker.

    Returns
    -------
    raw : mne.io.Raw
        Preloaded.

    Raises
    ------
    RecordingError
        Unreadable or truncated file, a "next part" outside the file's folder
        (:func:`eeg.io.references.check_references`), or a failed check of
        :func:`eeg.io.validate_raw`.
    """
    import mne

    from eeg.io.references import check_references

    path = check_exists(path)
    with wrap_errors(path, "FIF"):
        # a "next part" may name any file (absolute, ../, another rig's recording): only
        # files beside this one are followed, whatever MNE would open
        check_references(path)
        raw = mne.io.read_raw_fif(path, preload=True, verbose="error")
        check_no_dropped_annotations(raw, path)
    return validate_raw(raw, path, require_markers=require_markers)


def write_fif(path: str | Path, raw, *, overwrite: bool = False) -> Path:
    """Write a recording as FIF (``raw.save``, double precision: lossless); returns the path."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise RecordingError(path, "exists (pass overwrite=True)")
    raw.save(path, fmt="double", overwrite=overwrite, verbose="error")
    return path
