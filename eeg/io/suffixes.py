"""The one table of recording files: for each format its endings, the partner files it cannot
be read without, the optional side-cars read beside it, and the CSV dialects.

Imports nothing heavy (``errp --help`` reads it). Every consumer reads it from here:
:mod:`eeg.io` pairs each format with its reader or writer and sniffs CSVs with
:func:`csv_dialect`, ``errp simulate`` names its files from :data:`WRITE_SUFFIXES`,
``errp decode`` passes reader options by dialect, the platform's upload service derives the
endings it accepts (:func:`upload_suffixes`) and the archive members it unpacks, ``errp
upload`` finds the files that travel with a recording (:func:`files_of`), and the upload
page gets the same rules as JSON (:func:`as_json`, served by the recordings app).

A *partner* is a file of the recording itself (BrainVision's ``.eeg`` data and ``.vmrk``
markers, EEGLAB's ``.fdt`` data): the main file names it, and it must lie in the same
folder. A *side-car* is an optional file beside the recording, named after it, that a
reader takes when present (ErrP Lab's marker code table ``<name>.markers.json``; a BIDS
recording's ``<entities>_events.tsv`` / ``_channels.tsv``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "BIDS_EEG_SUFFIX",
    "BIDS_SIDECARS",
    "CSV_DIALECTS",
    "CSV_HEAD_BYTES",
    "FILE_FORMATS",
    "MARKER_SIDECARS",
    "READ_SUFFIXES",
    "WRITE_SUFFIXES",
    "ZIP_SUFFIX",
    "FileFormat",
    "Partner",
    "as_json",
    "bids_sidecars",
    "csv_dialect",
    "csv_dialect_of",
    "file_format",
    "files_of",
    "marker_sidecar",
    "recording_suffix",
    "upload_help",
    "upload_suffixes",
]


@dataclass(frozen=True)
class Partner:
    """A file a recording cannot be read without.

    Attributes
    ----------
    suffix : str
        Its usual ending (the main file's stem + ``suffix`` when the main file does not say).
    field : str
        Where the main file names it (BrainVision's ``DataFile``; EEGLAB's ``EEG.data``).
    required : bool
        False where the main file may hold the data itself (EEGLAB's single-file ``.set``).
    """

    suffix: str
    field: str
    required: bool = True


@dataclass(frozen=True)
class FileFormat:
    """One readable format.

    Attributes
    ----------
    name : str
        The reader's key (:data:`eeg.io.READERS`) and the stored ``file_format``.
    label : str
        What people call it.
    suffixes : tuple of str
        Endings of its main file, lower case.
    partners : tuple of Partner
        Files of the recording besides the main one (uploaded with it as one zip).
    sidecars : tuple of str
        Endings of optional side-cars ``<stem><ending>`` read beside it.
    write_suffix : str or None
        The ending ErrP Lab writes (None: read only).
    """

    name: str
    label: str
    suffixes: tuple[str, ...]
    partners: tuple[Partner, ...] = ()
    sidecars: tuple[str, ...] = ()
    write_suffix: str | None = None


MARKER_SIDECARS = (".markers.json", ".markers.tsv")
"""ErrP Lab's marker code table beside a recording of numeric codes (CSV, XDF)."""

BIDS_EEG_SUFFIX = "_eeg"
"""The BIDS suffix of an EEG recording's name (``sub-01_task-x_eeg.edf``)."""
BIDS_SIDECARS = ("_events.tsv", "_channels.tsv")
"""BIDS side-cars of a recording: its name without ``_eeg.<ext>`` plus these."""

ZIP_SUFFIX = ".zip"
"""How a recording with partners is uploaded: one zip of its files, flat."""

FILE_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("fif", "FIF", (".fif", ".fif.gz"), write_suffix=".fif"),
    FileFormat("edf", "EDF/EDF+", (".edf",), write_suffix=".edf"),
    FileFormat("bdf", "BDF/BDF+ (BioSemi, 24-bit)", (".bdf",)),
    FileFormat("gdf", "GDF", (".gdf",)),
    FileFormat(
        "brainvision",
        "BrainVision",
        (".vhdr",),
        partners=(Partner(".eeg", "DataFile"), Partner(".vmrk", "MarkerFile")),
        write_suffix=".vhdr",
    ),
    FileFormat(
        "eeglab", "EEGLAB", (".set",), partners=(Partner(".fdt", "EEG.data", required=False),)
    ),
    FileFormat("xdf", "XDF (LabRecorder)", (".xdf", ".xdfz"), sidecars=MARKER_SIDECARS),
    FileFormat("csv", "OpenViBE or BrainFlow CSV", (".csv",), sidecars=MARKER_SIDECARS),
)
"""Every readable format, in the order they are listed to people."""

CSV_DIALECTS: dict[str, bytes | None] = {"openvibe": b"Time:", "brainflow": None}
"""The ``.csv`` dialects by the bytes their first line starts with (None: any other); a
BrainFlow file is headerless, an OpenViBE file's header starts ``Time:<rate>Hz``."""

READ_SUFFIXES: dict[str, str] = {s: f.name for f in FILE_FORMATS for s in f.suffixes}
"""Readable recordings: ``suffix (lower case) -> format``."""

WRITE_SUFFIXES: dict[str, str] = {
    "fif": ".fif",
    "edf": ".edf",
    "brainvision": ".vhdr",
    "openvibe": ".csv",
    "brainflow": ".csv",
}
"""Writable formats: ``format -> suffix`` (the CSV dialects by name). A file name puts its
own ending before the suffix (MNE's ``_raw`` for the platform's files, BIDS' ``_eeg`` for
``errp simulate``)."""


def file_format(name: str) -> FileFormat | None:
    """The :class:`FileFormat` of a reader key (``"brainvision"``) or of a file name by its
    ending, else None."""
    by_name = {f.name: f for f in FILE_FORMATS}
    if name in by_name:
        return by_name[name]
    return by_name.get(READ_SUFFIXES.get(recording_suffix(name), ""))


def recording_suffix(name: str | Path) -> str:
    """The suffix of ``name`` that :data:`READ_SUFFIXES` knows (the longest: ``.fif.gz``
    before ``.gz``), else its last suffix; lower case."""
    lower = Path(name).name.lower()
    for suffix in sorted(READ_SUFFIXES, key=len, reverse=True):
        if lower.endswith(suffix):
            return suffix
    return Path(lower).suffix


def _stem(path: Path) -> str:
    """The name without its recording or side-car ending (``a.markers.json`` -> ``a``)."""
    name, lower = path.name, path.name.lower()
    side = [s for s in MARKER_SIDECARS if lower.endswith(s) and len(lower) > len(s)]
    suffix = side[0] if side else recording_suffix(path)
    return name[: len(name) - len(suffix)] if suffix and lower.endswith(suffix) else path.stem


CSV_HEAD_BYTES = max(len(p) for p in CSV_DIALECTS.values() if p)
"""How many first bytes of a CSV tell its dialect."""


def csv_dialect_of(head: bytes) -> str:
    """``"openvibe"`` or ``"brainflow"``: the :data:`CSV_DIALECTS` entry a CSV's first bytes
    ``head`` (at least :data:`CSV_HEAD_BYTES` of them where the file has them) start with."""
    fallback = next(name for name, prefix in CSV_DIALECTS.items() if prefix is None)
    return next(
        (name for name, prefix in CSV_DIALECTS.items() if prefix and head.startswith(prefix)),
        fallback,
    )


def csv_dialect(path: str | Path) -> str:
    """:func:`csv_dialect_of` the file's first bytes (a 60 MB first line is never read whole).

    Raises
    ------
    OSError
        The file cannot be opened.
    """
    with open(path, "rb") as handle:
        return csv_dialect_of(handle.read(CSV_HEAD_BYTES))


def marker_sidecar(path: str | Path) -> Path | None:
    """``<stem>.markers.json`` (else ``.tsv``) beside a recording whose format takes one, if it
    is a file; else None."""
    path = Path(path)
    fmt = file_format(path.name)
    if fmt is None:
        return None
    for ending in fmt.sidecars:
        candidate = path.with_name(_stem(path) + ending)
        if candidate.is_file():
            return candidate
    return None


def bids_sidecars(path: str | Path) -> dict[str, Path]:
    """The BIDS side-cars of a BIDS EEG recording that lie beside it: ``{ending: path}``
    (``_events.tsv``, ``_channels.tsv``); empty when the name does not end in ``_eeg.<ext>``."""
    path = Path(path)
    stem = _stem(path)
    if not stem.endswith(BIDS_EEG_SUFFIX):
        return {}
    base = stem[: -len(BIDS_EEG_SUFFIX)]
    out = {}
    for ending in BIDS_SIDECARS:
        candidate = path.with_name(base + ending)
        if candidate.is_file() or candidate.is_symlink():  # a link: its reader judges it
            out[ending] = candidate
    return out


def files_of(names: list[str]) -> dict[str, list[str]]:
    """Group file names (paths) into recordings: ``{main name: [its partners and side-cars]}``.

    A partner or side-car travels with the recording of the same folder and stem that is
    among ``names`` (a BIDS ``_events.tsv`` / ``_channels.tsv`` with the ``_eeg`` recording
    of its entities); one without its recording stays a recording of its own (whose reader or
    upload then says what is missing). The order of ``names`` is kept.
    """

    def key(name: str) -> str:
        path = Path(name)
        return str(path.with_name(_stem(path))).lower()

    mains: dict[str, list[tuple[str, FileFormat]]] = {}
    bids: dict[str, str] = {}  # a BIDS side-car's name (lower case) -> its recording
    for name in names:
        fmt = file_format(name)
        if fmt is not None and recording_suffix(name) in fmt.suffixes:
            stem = key(name)
            mains.setdefault(stem, []).append((name, fmt))
            if stem.endswith(BIDS_EEG_SUFFIX):
                for ending in BIDS_SIDECARS:
                    bids.setdefault(stem[: -len(BIDS_EEG_SUFFIX)] + ending, name)
    out: dict[str, list[str]] = {}
    for name in names:
        low = name.lower()
        owner = bids.get(low)
        for main, fmt in mains.get(key(name), []):
            endings = [p.suffix for p in fmt.partners] + list(fmt.sidecars)
            if main != name and any(low.endswith(e) for e in endings):
                owner = main
                break
        if owner is not None:
            out.setdefault(owner, []).append(name)
    taken = {n for others in out.values() for n in others}
    return {name: out.get(name, []) for name in names if name not in taken}


def upload_suffixes() -> dict[str, str]:
    """The endings an upload may have -> format: every readable format whose recording is one
    file (a format whose partners are all optional too, e.g. a single-file ``.set``), and
    :data:`ZIP_SUFFIX` for a recording with its partners (the format is its main member's)."""
    single = {
        s: f
        for s, f in READ_SUFFIXES.items()
        if not any(p.required for p in (file_format(f) or FileFormat(f, f, ())).partners)
    }
    return {**single, ZIP_SUFFIX: "zip"}


def upload_help() -> str:
    """The formats an upload takes, for people: each one's label and endings, a recording
    with required partners as a zip of its files."""
    parts = []
    for f in FILE_FORMATS:
        zipped = any(p.required for p in f.partners)
        endings = ZIP_SUFFIX if zipped else "/".join(f.suffixes)
        partners = "+".join([f.suffixes[0], *(p.suffix for p in f.partners)])
        optional = "+".join(p.suffix for p in f.partners)
        also = f" of {partners}" if zipped else (f" (or a {ZIP_SUFFIX} with its {optional})"
                                                  if f.partners else "")  # fmt: skip
        parts.append(f"{f.label} {endings}{also}")
    return ", ".join(parts)


def as_json() -> dict:
    """The table for the upload page: formats with their endings, partners and side-cars, the
    endings an upload takes, and the archive ending."""
    return {
        "formats": [
            {
                "name": f.name,
                "label": f.label,
                "suffixes": list(f.suffixes),
                "partners": [
                    {"suffix": p.suffix, "field": p.field, "required": p.required}
                    for p in f.partners
                ],
                "sidecars": list(f.sidecars),
            }
            for f in FILE_FORMATS
        ],
        "upload_suffixes": sorted(upload_suffixes()),
        "zip_suffix": ZIP_SUFFIX,
        "bids": {"eeg_suffix": BIDS_EEG_SUFFIX, "sidecars": list(BIDS_SIDECARS)},
    }
