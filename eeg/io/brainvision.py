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


MAX_HEADER_BYTES = 1024 * 1024
"""Largest ``.vhdr`` read (a 256-channel header is about 20 kB)."""
MAX_HEADER_LINES = 20_000
MAX_MARKER_BYTES = 32 * 1024 * 1024
"""Largest ``.vmrk`` read (200 000 markers of about 40 bytes: days of one a second)."""
MAX_MARKER_LINES = 500_000


def _check_header_size(path: Path, *, max_bytes: int, max_lines: int, what: str) -> None:
    """Refuse a header or marker file too large to be one before any parser reads it (a
    ``.vhdr`` of 14 million short lines costs ConfigParser gigabytes)."""
    from eeg.io._common import check_lines

    if path.stat().st_size > max_bytes:
        raise RecordingError(path, f"the {what} is larger than {max_bytes // 1024} kB")
    check_lines(path, max_line_bytes=max_bytes, max_lines=max_lines, what=what)


def _references(vhdr: Path) -> tuple[Path, Path | None]:
    """The data and marker files the header names, as MNE resolves them, after
    :func:`eeg.io.references.check_references` refused any outside the header's folder."""
    from eeg.io.references import brainvision_references, check_references

    check_references(vhdr)
    names = brainvision_references(vhdr)
    marker = names["MarkerFile"]
    return vhdr.parent / names["DataFile"], (vhdr.parent / marker if marker else None)


def _check_sizes(vhdr: Path, eeg: Path) -> None:
    """Header fields present and the ``.eeg`` size a whole number of samples (fields read
    by MNE's parser, as the reader reads them)."""
    from mne.io.brainvision.brainvision import _aux_hdr_info

    with wrap_errors(vhdr, "BrainVision"):
        _, cfg, section, _, _ = _aux_hdr_info(str(vhdr))
    n_ch = cfg.get(section, "NumberOfChannels", fallback="").strip()
    if not n_ch.isdigit() or not 0 < int(n_ch) <= 4096:
        raise RecordingError(vhdr, "the header's NumberOfChannels is not a channel count")
    if not eeg.is_file():
        raise RecordingError(vhdr, f"data file {eeg.name[:60]} is missing (the header names it)")
    data_format = cfg.get(section, "DataFormat", fallback="BINARY").strip().upper()
    if data_format == "BINARY":
        width = _BYTES.get(cfg.get("Binary Infos", "BinaryFormat", fallback="INT_16").upper())
        size = eeg.stat().st_size
        if width and size % (width * int(n_ch)):
            raise RecordingError(
                vhdr,
                f"the data file holds {size} bytes, not a whole number of {n_ch}-channel "
                "samples (truncated?)",
            )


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
    _check_header_size(path, max_bytes=MAX_HEADER_BYTES, max_lines=MAX_HEADER_LINES,
                       what="BrainVision header")  # fmt: skip
    eeg, marker = _references(path)
    if marker is not None and marker.is_file():
        _check_header_size(marker, max_bytes=MAX_MARKER_BYTES, max_lines=MAX_MARKER_LINES,
                           what="BrainVision marker file")  # fmt: skip
    _check_sizes(path, eeg)
    with wrap_errors(path, "BrainVision"):
        raw = mne.io.read_raw_brainvision(path, preload=True, verbose="error")
        check_no_dropped_annotations(
            raw, path, source=marker if marker and marker.is_file() else None
        )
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
    Every marker is written on its nearest sample (:func:`_onsets_on_their_samples`: MNE's
    export alone truncates, putting markers one sample early at rates such as 256 Hz).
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
    _onsets_on_their_samples(eeg_only)
    mne.export.export_raw(path, eeg_only, fmt="brainvision", overwrite=overwrite, verbose="error")
    return path


def _onsets_on_their_samples(raw) -> None:
    """Move each annotation onset of ``raw`` (a copy) a quarter sample past its nearest sample.

    MNE's export turns an onset into a sample by truncation (``raw.time_as_index``), and
    onsets are held to the microsecond: ``k / 256`` s becomes a hair below sample ``k`` and
    is written on ``k - 1`` (39 % of markers at 256 Hz). The nearest sample plus a quarter
    is written on that sample whether the export truncates or rounds.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        Changed in place; annotation onsets in seconds (MNE's ``first_time`` included).
    """
    import mne

    ann = raw.annotations
    if not len(ann):
        return
    sfreq = float(raw.info["sfreq"])
    samples = np.round((np.asarray(ann.onset, dtype=float) - raw.first_time) * sfreq)
    onsets = raw.first_time + (samples + 0.25) / sfreq
    raw.set_annotations(
        mne.Annotations(onsets, ann.duration, ann.description, orig_time=ann.orig_time),
        verbose="error",
    )
