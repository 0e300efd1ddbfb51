"""Session files: readers into the canonical recording, writers out of it.

The canonical recording is an :class:`mne.io.Raw` in volts whose annotations are the SAP
marker texts of :mod:`eeg.markers` (see :mod:`eeg.io.base`). Thin typed readers, one module
per format, each ending in :func:`validate_raw` and raising :class:`RecordingError`
(``path``, ``problem``) on anything wrong; none drops a marker silently.

========================  ===========================  ============================
format                    reader                       writer
========================  ===========================  ============================
FIF (``.fif``)            :func:`read_fif`             :func:`write_fif`
EDF/EDF+/BDF/BDF+         :func:`read_edf`             :func:`write_edf` (EDF+)
GDF (``.gdf``)            :func:`read_gdf`             --
BrainVision (``.vhdr``)   :func:`read_brainvision`     :func:`write_brainvision`
EEGLAB (``.set``/.fdt)    :func:`read_eeglab`          --
BrainFlow CSV             :func:`read_brainflow_csv`   :func:`write_brainflow_csv`
OpenViBE CSV              :func:`read_openvibe_csv`    :func:`write_openvibe_csv`
XDF (LabRecorder)         :func:`read_xdf`             --
========================  ===========================  ============================

:func:`read_recording` picks the reader by extension and a CSV's by its dialect (both from
:mod:`eeg.io.suffixes`, the one table of recording files), and :func:`write_recording` the
writer by ``fmt``. A BIDS recording (``<entities>_eeg.<ext>``) takes its events and channel
types from the ``_events.tsv`` / ``_channels.tsv`` beside it, and
:func:`eeg.io.bids_dataset.bids_recordings` lists a dataset folder's recordings. Every writer
and reader keeps each marker on its sample at any rate (256, 500, 512 Hz tested).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from eeg.io.base import RecordingError, annotation_onsets, saps_from_raw, validate_raw
from eeg.io.brainflow_csv import read_brainflow_csv, write_brainflow_csv
from eeg.io.brainvision import read_brainvision, write_brainvision
from eeg.io.edf import read_edf, read_gdf, write_edf
from eeg.io.eeglab import read_eeglab
from eeg.io.fif import read_fif, write_fif
from eeg.io.openvibe_csv import read_openvibe_csv, write_openvibe_csv
from eeg.io.suffixes import (
    READ_SUFFIXES,
    WRITE_SUFFIXES,
    bids_sidecars,
    csv_dialect,
    recording_suffix,
)
from eeg.io.xdf import read_xdf

__all__ = [
    "FORMATS",
    "READERS",
    "RecordingError",
    "annotation_onsets",
    "read_brainflow_csv",
    "read_brainvision",
    "read_edf",
    "read_eeglab",
    "read_gdf",
    "read_fif",
    "read_openvibe_csv",
    "read_recording",
    "read_xdf",
    "recording_suffix",
    "saps_from_raw",
    "validate_raw",
    "write_brainflow_csv",
    "write_brainvision",
    "write_edf",
    "write_fif",
    "write_openvibe_csv",
    "write_recording",
]

_WRITERS = {
    "fif": write_fif,
    "edf": write_edf,
    "brainvision": write_brainvision,
    "openvibe": write_openvibe_csv,
    "brainflow": write_brainflow_csv,
}
FORMATS: dict[str, tuple[str, Callable[..., Any]]] = {
    name: (WRITE_SUFFIXES[name], writer) for name, writer in _WRITERS.items()
}
"""Writable formats: ``name -> (suffix, writer)`` (suffixes from :mod:`eeg.io.suffixes`)."""


CSV_READERS: dict[str, Callable[..., Any]] = {
    "openvibe": read_openvibe_csv,
    "brainflow": read_brainflow_csv,
}
"""The reader of each CSV dialect (:data:`eeg.io.suffixes.CSV_DIALECTS`)."""


def _read_csv(path: Path, **kwargs):
    """The reader of the file's dialect (:func:`eeg.io.suffixes.csv_dialect`)."""
    try:
        dialect = csv_dialect(path)
    except OSError as exc:
        raise RecordingError(path, "cannot open the file", detail=str(exc)) from None
    return CSV_READERS[dialect](path, **kwargs)


READERS: dict[str, Callable[..., Any]] = {
    "fif": read_fif,
    "edf": read_edf,
    "bdf": read_edf,
    "gdf": read_gdf,
    "brainvision": read_brainvision,
    "eeglab": read_eeglab,
    "xdf": read_xdf,
    "csv": _read_csv,
}
"""Readers by format; :func:`read_recording` finds the format of a file's suffix in
:data:`eeg.io.suffixes.READ_SUFFIXES`. A new format: its suffix there, its reader here."""


def read_recording(path: str | Path, **kwargs):
    """Read any supported session file into the canonical recording.

    Parameters
    ----------
    path : str or Path
        Any ending of :data:`eeg.io.suffixes.READ_SUFFIXES` (FIF, EDF, BDF, GDF, BrainVision
        ``.vhdr``, EEGLAB ``.set``, OpenViBE or BrainFlow ``.csv``, XDF).
    **kwargs
        Passed to the format's reader (e.g. ``board=`` for BrainFlow, ``unit=`` for XDF).

    Returns
    -------
    raw : mne.io.Raw
        Volts, SAP marker annotations (or the file's own events). A BIDS recording
        (``<entities>_eeg.<ext>``) with ``_events.tsv`` / ``_channels.tsv`` beside it takes
        its events and channel types from them (:mod:`eeg.io.bids_dataset`).

    Raises
    ------
    RecordingError
        Unknown extension, missing file, or any problem the reader finds.
    """
    path = Path(path)
    suffix = recording_suffix(path)
    if not path.exists():
        raise RecordingError(path, "no such file")
    if suffix not in READ_SUFFIXES:
        raise RecordingError(
            path, f"unknown recording format {suffix!r} (known: {' '.join(READ_SUFFIXES)})"
        )
    raw = READERS[READ_SUFFIXES[suffix]](path, **kwargs)
    sidecars = bids_sidecars(path)
    if sidecars:  # a BIDS recording: its events and channels tables are the dataset's word
        from eeg.io.bids_dataset import apply_bids_sidecars

        raw = validate_raw(apply_bids_sidecars(raw, path, sidecars), path)
    return raw


def write_recording(
    path: str | Path, raw, fmt: str | None = None, *, overwrite: bool = False, **kwargs
) -> Path:
    """Write a recording; ``fmt`` one of :data:`FORMATS` (default: from the extension).

    Returns the main file's path (the ``.vhdr`` for BrainVision, the ``.csv`` for CSVs).
    """
    path = Path(path)
    if fmt is None:
        suffix = path.suffix.lower()
        # a suffix one writable format owns (.csv is two: OpenViBE and BrainFlow)
        owners = [name for name, (ending, _) in FORMATS.items() if ending == suffix]
        fmt = owners[0] if len(owners) == 1 else None
        if fmt is None:
            raise RecordingError(
                path, f"cannot infer the format from {suffix!r}; pass fmt= ({', '.join(FORMATS)})"
            )
    if fmt not in FORMATS:
        raise RecordingError(path, f"unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    out = FORMATS[fmt][1](path, raw, overwrite=overwrite, **kwargs)
    return out[0] if isinstance(out, tuple) else out
