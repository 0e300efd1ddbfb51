"""BrainVision (``.vhdr`` header + ``.vmrk`` markers + ``.eeg`` binary).

The writer produces BrainVision Core Data Format 1.0: UTF-8, multiplexed IEEE float32
samples in µV, one ``New Segment`` marker, and one ``Comment`` marker per annotation whose
description is the SAP marker text (commas would be escaped as ``\\1``; the SAP grammar has
none). The reader is MNE's; it strips the ``<type>/`` prefix MNE adds to SAP markers, so the
annotations hold the bare marker texts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eeg.io._common import check_exists, check_no_dropped_annotations, wrap_errors
from eeg.io.base import RecordingError, validate_raw
from eeg.markers import is_sap_marker

__all__ = ["read_brainvision", "write_brainvision"]

_BYTES = {"IEEE_FLOAT_32": 4, "INT_16": 2, "INT_32": 4, "UINT_16": 2}


def _check_sizes(vhdr: Path) -> None:
    """Header fields present and the ``.eeg`` size a whole number of samples."""
    import re

    text = vhdr.read_text(encoding="utf-8", errors="replace")
    fields = {}
    for key in ("DataFile", "MarkerFile", "NumberOfChannels", "BinaryFormat", "DataFormat"):
        m = re.search(rf"^{key}=(.*)$", text, re.MULTILINE)
        fields[key] = m.group(1).strip() if m else None
    for key in ("DataFile", "NumberOfChannels"):
        if not fields[key]:
            raise RecordingError(vhdr, f"header has no {key}")
    eeg = vhdr.parent / fields["DataFile"]
    if not eeg.exists():
        raise RecordingError(vhdr, f"data file {eeg.name} is missing")
    if fields["MarkerFile"] and not (vhdr.parent / fields["MarkerFile"]).exists():
        raise RecordingError(vhdr, f"marker file {fields['MarkerFile']} is missing")
    if (fields["DataFormat"] or "BINARY").upper() == "BINARY":
        width = _BYTES.get((fields["BinaryFormat"] or "INT_16").upper())
        n_ch = int(fields["NumberOfChannels"])
        if width and eeg.stat().st_size % (width * n_ch):
            raise RecordingError(
                vhdr,
                f"{eeg.name} holds {eeg.stat().st_size} bytes, not a whole number of "
                f"{n_ch}-channel samples (truncated?)",
            )


def _marker_file(vhdr: Path) -> Path | None:
    import re

    m = re.search(
        r"^MarkerFile=(.*)$", vhdr.read_text(encoding="utf-8", errors="replace"), re.MULTILINE
    )
    return vhdr.parent / m.group(1).strip() if m and m.group(1).strip() else None


def read_brainvision(path: str | Path, *, require_markers: bool = False):
    """Read a BrainVision recording (give the ``.vhdr``) and validate it.

    Returns
    -------
    raw : mne.io.Raw
        Preloaded, volts; SAP marker annotations without MNE's ``<type>/`` prefix, other
        markers as MNE names them (``Stimulus/S  1``, ``New Segment/``, ...).
    """
    import mne

    path = check_exists(path)
    if path.suffix.lower() != ".vhdr":
        raise RecordingError(path, "give the BrainVision header file (.vhdr)")
    _check_sizes(path)
    with wrap_errors(path, "BrainVision"):
        raw = mne.io.read_raw_brainvision(path, preload=True, verbose="error")
        check_no_dropped_annotations(raw, path, source=_marker_file(path))
    ann = raw.annotations
    desc = [d.split("/", 1)[1] if "/" in d and is_sap_marker(d) else d for d in ann.description]
    if list(desc) != list(ann.description):
        raw.set_annotations(
            mne.Annotations(ann.onset, ann.duration, desc, orig_time=ann.orig_time), verbose="error"
        )
    return validate_raw(raw, path, require_markers=require_markers)


def write_brainvision(path: str | Path, raw, *, overwrite: bool = False) -> Path:
    """Write ``<name>.vhdr``, ``<name>.vmrk``, ``<name>.eeg``; returns the ``.vhdr`` path.

    Through :func:`mne.export.export_raw` (which writes with pybv, the BrainVision writer MNE
    maintains): EEG channels only, float32 samples, one ``Comment`` marker per annotation
    (commas coded as ``\\1``, as the format says), the measurement date in the header.
    """
    import mne

    path = Path(path)
    if path.suffix.lower() != ".vhdr":
        path = path.with_suffix(".vhdr")
    vmrk, eeg = path.with_suffix(".vmrk"), path.with_suffix(".eeg")
    for p in (path, vmrk, eeg):
        if p.exists() and not overwrite:
            raise RecordingError(p, "exists (pass overwrite=True)")
    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    eeg_only = raw.copy().pick(picks)
    if not np.isfinite(eeg_only.get_data()).all():
        raise RecordingError(path, "cannot write NaN/infinite samples")
    for description in eeg_only.annotations.description:
        if "\n" in description or "\r" in description:
            raise RecordingError(path, f"marker {description!r} contains a line break")
    mne.export.export_raw(path, eeg_only, fmt="brainvision", overwrite=overwrite, verbose="error")
    return path
