"""The one table of recording file endings: which suffix is which format.

Imports nothing heavy (``errp --help`` reads it): :mod:`eeg.io` pairs each entry with its
reader or writer, ``errp simulate`` names its files from it, and the platform's upload
service derives the endings it accepts from it.
"""

from __future__ import annotations

from pathlib import Path

READ_SUFFIXES: dict[str, str] = {
    ".fif": "fif",
    ".fif.gz": "fif",
    ".edf": "edf",
    ".bdf": "bdf",
    ".vhdr": "brainvision",
    ".xdf": "xdf",
    ".xdfz": "xdf",
    ".csv": "csv",  # OpenViBE or BrainFlow, told apart by the header
}
"""Readable recordings: ``suffix (lower case) -> format``."""

WRITE_SUFFIXES: dict[str, str] = {
    "fif": ".fif",
    "edf": ".edf",
    "brainvision": ".vhdr",
    "openvibe": ".csv",
    "brainflow": ".csv",
}
"""Writable formats: ``format -> suffix``. A file name puts its own ending before the suffix
(MNE's ``_raw`` for the platform's files, BIDS' ``_eeg`` for ``errp simulate``)."""


def recording_suffix(name: str | Path) -> str:
    """The suffix of ``name`` that :data:`READ_SUFFIXES` knows (the longest: ``.fif.gz``
    before ``.gz``), else its last suffix; lower case."""
    lower = Path(name).name.lower()
    for suffix in sorted(READ_SUFFIXES, key=len, reverse=True):
        if lower.endswith(suffix):
            return suffix
    return Path(lower).suffix
