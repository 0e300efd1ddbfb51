"""Reading an EEG-BIDS dataset: its recordings, and each recording's ``_events.tsv`` /
``_channels.tsv`` side-cars (:data:`eeg.io.suffixes.BIDS_SIDECARS`).

A dataset folder holds ``sub-<label>/[ses-<label>/]eeg/<entities>_eeg.<ext>`` recordings
(EDF, BDF, BrainVision, EEGLAB, FIF...), each with its side-cars beside it. The events table
is the dataset's word on the events: its rows replace the data file's own annotations (a
``sample`` column, where there is one, puts each on its exact sample; else ``onset`` in
seconds), named by ``trial_type`` (else ``value``) as the table has them; ErrP Lab's own
export (:mod:`eeg.bids`) keeps each ``sap/v1`` marker in a ``sap`` column, which then names
the event. A data file that holds ``sap/v1`` markers itself keeps them. The channels table
gives each channel its type (EEG, EOG, ECG, EMG, MISC, TRIG...) and marks ``bad`` ones.

Every byte is the dataset author's: a side-car is a bounded TSV (size, lines, line length),
every channel it names must be one of the data file's, every event must lie in the data, and
no file of the dataset may be a symbolic link that leads out of its folder.
"""

from __future__ import annotations

import csv
import logging
import os
from pathlib import Path

import numpy as np

from eeg.io.base import RecordingError
from eeg.io.suffixes import (
    BIDS_EEG_SUFFIX,
    BIDS_SIDECARS,
    READ_SUFFIXES,
    bids_sidecars,
    recording_suffix,
)
from eeg.markers import is_sap_marker

__all__ = ["apply_bids_sidecars", "bids_recordings", "read_tsv"]

logger = logging.getLogger(__name__)

EVENTS, CHANNELS = BIDS_SIDECARS

MAX_TSV_BYTES = 32 * 1024 * 1024
MAX_TSV_ROWS = 500_000
MAX_RECORDINGS = 10_000

CHANNEL_TYPES = {
    "EEG": "eeg", "EOG": "eog", "HEOG": "eog", "VEOG": "eog", "ECG": "ecg", "EMG": "emg",
    "MISC": "misc", "TRIG": "stim", "REF": "misc", "GSR": "gsr", "RESP": "resp",
    "TEMP": "temperature", "PPG": "bio", "SYSCLOCK": "syst", "AUDIO": "misc",
}  # fmt: skip
"""BIDS channel types -> MNE's."""


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def bids_recordings(folder: str | Path) -> list[Path]:
    """The EEG recordings of a BIDS dataset folder, sorted.

    Parameters
    ----------
    folder : str or Path
        The dataset's root (where ``dataset_description.json`` is) or any folder within it.

    Returns
    -------
    list of Path
        Every ``sub-*/[ses-*/]eeg/*_eeg.<ext>`` file whose ending ErrP Lab reads.

    Raises
    ------
    RecordingError
        Not a folder, a symbolic link in it that leads outside it, or no recording at all.
    """
    root = Path(folder)
    if not root.is_dir():
        raise RecordingError(root, "not a folder")
    found = []
    for here, dirs, files in os.walk(root, followlinks=False):
        here_path = Path(here)
        for name in sorted(dirs + files):
            entry = here_path / name
            if entry.is_symlink() and not _inside(entry, root):
                raise RecordingError(
                    entry, "a symbolic link that leads outside the dataset folder: refused"
                )
        dirs[:] = sorted(d for d in dirs if not (here_path / d).is_symlink())
        if here_path.name != "eeg":
            continue
        for name in sorted(files):
            suffix = recording_suffix(name)
            if suffix in READ_SUFFIXES and name[: -len(suffix)].endswith(BIDS_EEG_SUFFIX):
                found.append(here_path / name)
                if len(found) > MAX_RECORDINGS:
                    raise RecordingError(root, f"more than {MAX_RECORDINGS} recordings")
    if not found:
        raise RecordingError(
            root,
            "no EEG recording in the folder (a BIDS dataset keeps them as "
            "sub-<label>/[ses-<label>/]eeg/<entities>_eeg.<ext>)",
        )
    return found


def read_tsv(path: Path) -> list[dict[str, str]]:
    """The rows of a BIDS ``.tsv`` (a header line, tab-separated) as dicts, bounded.

    Raises
    ------
    RecordingError
        Too large, too many rows, a line too long, no header, or rows of the wrong width.
    """
    from eeg.io._common import MAX_LINE_BYTES, check_lines

    if path.is_symlink() and not _inside(path, path.parent):
        raise RecordingError(path, "a symbolic link that leads outside the recording's folder")
    if path.stat().st_size > MAX_TSV_BYTES:
        raise RecordingError(path, f"larger than {MAX_TSV_BYTES // 1024**2} MB")
    check_lines(path, max_line_bytes=MAX_LINE_BYTES, max_lines=MAX_TSV_ROWS + 1, what="table")
    with open(path, encoding="utf-8-sig", errors="replace", newline="") as handle:
        rows = list(csv.reader(handle, delimiter="\t"))
    if not rows or not rows[0]:
        raise RecordingError(path, "no header line")
    header = [h.strip() for h in rows[0]]
    out = []
    for i, row in enumerate(rows[1:], start=2):
        if not row or row == [""]:
            continue
        if len(row) != len(header):
            raise RecordingError(path, f"line {i} has {len(row)} columns, the header {len(header)}")
        out.append(dict(zip(header, (v.strip() for v in row), strict=True)))
    return out


def _events(raw, path: Path, table: Path):
    """``(onsets in s from the first sample, descriptions)`` of an ``_events.tsv``."""
    rows = read_tsv(table)
    if rows and "onset" not in rows[0]:
        raise RecordingError(table, "no 'onset' column")
    sfreq = float(raw.info["sfreq"])
    n_times = raw.n_times
    onsets, texts = [], []
    for i, row in enumerate(rows, start=2):
        name = row.get("trial_type", "n/a")
        if is_sap_marker(row.get("sap", "")):  # ErrP Lab's own export: the marker itself
            name = row["sap"]
        if name in ("", "n/a"):
            name = row.get("value", "n/a")
        if name in ("", "n/a"):
            raise RecordingError(table, f"line {i} names no event (trial_type and value n/a)")
        try:
            if row.get("sample", "n/a") not in ("", "n/a"):
                sample = float(row["sample"])
                if sample != int(sample):
                    raise ValueError(row["sample"])
                onset = int(sample) / sfreq
            else:
                onset = float(row["onset"])
        except ValueError:
            raise RecordingError(
                table, f"line {i}: onset/sample {row.get('onset')!r} is not a number"
            ) from None
        if not np.isfinite(onset) or not 0 <= round(onset * sfreq) < n_times:
            raise RecordingError(
                table,
                f"line {i}: event {name[:40]!r} at {onset:g} s lies outside the data "
                f"(0-{n_times / sfreq:g} s of {path.name})",
            )
        onsets.append(onset)
        texts.append(name)
    return onsets, texts


def _channels(raw, table: Path) -> None:
    rows = read_tsv(table)
    if rows and not {"name", "type"} <= set(rows[0]):
        raise RecordingError(table, "needs 'name' and 'type' columns")
    names = [r["name"] for r in rows]
    unknown = [n for n in names if n not in raw.ch_names]
    if unknown:
        raise RecordingError(
            table, f"names channel {unknown[0][:40]!r}, which the data file does not have"
        )
    missing = [n for n in raw.ch_names if n not in names]
    if missing:
        raise RecordingError(table, f"does not list the data file's channel {missing[0]!r}")
    types = {}
    for row in rows:
        kind = CHANNEL_TYPES.get(row["type"].upper())
        if kind is None:
            raise RecordingError(table, f"channel {row['name']!r} has unknown type {row['type']!r}")
        types[row["name"]] = kind
    changed = {n: t for n, t in types.items() if raw.get_channel_types([n])[0] != t}
    if changed:
        raw.set_channel_types(changed, on_unit_change="ignore", verbose="error")
    raw.info["bads"] = [r["name"] for r in rows if r.get("status", "").lower() == "bad"]


def apply_bids_sidecars(raw, path: str | Path, sidecars: dict[str, Path] | None = None):
    """Give ``raw`` (read from ``path``) its BIDS ``_channels.tsv`` types and bad channels and
    its ``_events.tsv`` events, when they lie beside it.

    Parameters
    ----------
    raw : mne.io.BaseRaw
        Changed in place (and returned).
    path : str or Path
        The recording (``<entities>_eeg.<ext>``).
    sidecars : dict, optional
        ``{ending: path}`` (default :func:`eeg.io.suffixes.bids_sidecars` of ``path``).

    Returns
    -------
    raw : mne.io.BaseRaw
        The events table's rows as its annotations (the data file's own replaced); its stim
        channels, whose triggers the table has listed, typed ``misc`` so that they are not
        counted twice.

    Raises
    ------
    RecordingError
        A side-car that is not a valid table, names a channel the data lacks, or places an
        event outside the data; the error names the side-car and the line.
    """
    import mne

    path = Path(path)
    sidecars = bids_sidecars(path) if sidecars is None else sidecars
    if CHANNELS in sidecars:
        _channels(raw, sidecars[CHANNELS])
    own = any(is_sap_marker(d) for d in raw.annotations.description)
    if EVENTS in sidecars and own:
        # ErrP Lab's own BIDS export: the data file's sap/v1 markers are the events (its
        # table is derived from them, one outcome per row)
        logger.info("%s: sap/v1 markers in the file; %s not used", path, sidecars[EVENTS].name)
    elif EVENTS in sidecars:
        onsets, texts = _events(raw, path, sidecars[EVENTS])
        raw.set_annotations(
            # orig_time None: onsets from the first sample, as the table has them
            mne.Annotations(np.asarray(onsets, dtype=float), np.zeros(len(onsets)), texts),
            verbose="error",
        )
        stim = [raw.ch_names[i] for i in mne.pick_types(raw.info, stim=True, exclude=[])]
        if stim and texts:
            raw.set_channel_types(dict.fromkeys(stim, "misc"), verbose="error")
        logger.info("%s: %d event(s) from %s", path, len(texts), sidecars[EVENTS].name)
    return raw
