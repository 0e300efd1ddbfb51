"""The files a recording names besides itself, found by the parser its reading library uses.

A BrainVision header names its data and marker files (``DataFile`` / ``MarkerFile``); a FIF
file may name its "next part" (a split recording). MNE opens whatever they name, relative to
the header's folder or anywhere (``/etc/passwd``, ``../other_rig/original.fif``). Reading the
names with the library's own parser (MNE's ConfigParser set-up for BrainVision: ``=`` or
``:``, any case, continuation lines, only what comes before ``[Comment]``; MNE's FIF tree
walk for split files) means a syntax the library accepts cannot slip past the check.

Every name must be a bare file name (no ``/``, not ``..``, not the recording itself): a file
directly beside the recording. Anything else is refused with one message that names the field and never depends on
what exists where it points (no "missing", no size), so the answer tells a prober nothing.

An EEGLAB ``.set`` names its ``.fdt`` in its ``data`` field (or itself, when the samples are
inside; :mod:`eeg.io.eeglab`). EDF/EDF+/BDF, GDF, XDF and the CSV formats name no other file.
"""

from __future__ import annotations

import os
from pathlib import Path

from eeg.io.base import RecordingError

__all__ = [
    "REFERENCE_OUTSIDE",
    "brainvision_references",
    "check_references",
    "eeglab_data_name",
    "eeglab_header",
    "fif_references",
    "plain_name",
    "referenced_files",
]

REFERENCE_OUTSIDE = (
    "{field} names a file that is not part of this recording; a recording may refer only to "
    "its own files, in its own folder"
)
"""The one message for every reference that leaves the folder (``{field}`` is the field)."""


def brainvision_references(vhdr: str | Path) -> dict[str, str | None]:
    """``{"DataFile": value, "MarkerFile": value or None}`` as MNE reads them from a header.

    Uses MNE's own header parser (``mne.io.brainvision.brainvision._aux_hdr_info``: the part
    before ``[Comment]``, ConfigParser without interpolation), so ``DataFile: x``,
    ``datafile = x``, continuation lines and duplicate sections mean here what they mean to
    the reader.

    Raises
    ------
    RecordingError
        The header does not parse, or names no ``DataFile``.
    """
    import configparser

    from mne.io.brainvision.brainvision import _aux_hdr_info

    vhdr = Path(vhdr)
    try:
        _, cfg, section, _, _ = _aux_hdr_info(str(vhdr))
    except (configparser.Error, ValueError, RuntimeError, LookupError, UnicodeError) as exc:
        raise RecordingError(
            vhdr,
            "the header is not a valid BrainVision header (its [Common Infos] section does not "
            "parse)",
            detail=f"{type(exc).__name__}: {exc}",
        ) from None
    try:
        data_file = cfg.get(section, "DataFile")
    except (configparser.NoOptionError, configparser.NoSectionError):
        raise RecordingError(vhdr, "the header names no DataFile") from None
    try:
        marker_file = cfg.get(section, "MarkerFile") or None
    except (configparser.NoOptionError, configparser.NoSectionError):
        marker_file = None
    return {"DataFile": data_file, "MarkerFile": marker_file}


def fif_references(path: str | Path) -> list[str]:
    """The file names a FIF file's reference blocks hold (its "next part"), as written.

    MNE follows :func:`mne._fiff.open._get_next_fname`: a ``FIFF_REF_FILE_NAME`` joined to
    the file's folder (an absolute name stays absolute), or a name made from
    ``FIFF_REF_FILE_NUM``. Returned: every ``FIFF_REF_FILE_NAME`` of every reference block,
    and the name MNE would follow where it made one from the number.
    """
    from mne._fiff.constants import FIFF
    from mne._fiff.open import _get_next_fname, fiff_open
    from mne._fiff.tag import read_tag
    from mne._fiff.tree import dir_tree_find

    path = Path(path)
    names: list[str] = []
    fid, tree, _ = fiff_open(path, verbose="error")
    with fid:
        for block in dir_tree_find(tree, FIFF.FIFFB_REF):
            for entry in block["directory"]:
                if entry.kind == FIFF.FIFF_REF_FILE_NAME:
                    names.append(str(read_tag(fid, entry.pos).data))
        following = _get_next_fname(fid, path, tree)
        if following is not None and not names:  # made from the part number, beside it
            names.append(Path(following).name)
    return names


def eeglab_header(path: str | Path):
    """The ``EEG`` structure of a ``.set`` without its samples, as MNE reads it.

    Returns
    -------
    eeg : mne.utils.Bunch
        ``nbchan``, ``pnts``, ``trials``, ``srate``, ``data`` (a file name, or the samples of
        a single-file ``.set``), ``event``, ...

    Raises
    ------
    RecordingError
        Not a MATLAB file of an EEGLAB structure.
    """
    from mne.io.eeglab.eeglab import _check_load_mat
    from scipy.io.matlab import MatReadError

    from eeg.io._common import wrap_errors

    path = Path(path)
    with wrap_errors(path, "EEGLAB"):
        try:
            eeg = _check_load_mat(str(path), None, preload=False)
        except MatReadError as exc:  # not one of the exceptions wrap_errors knows
            raise ValueError(str(exc)) from exc
    return eeg


def eeglab_data_name(path: str | Path, eeg) -> str | None:
    """The name of the file the ``.set`` ``path`` keeps its samples in, as written in its
    ``data`` field; None when they are inside the ``.set`` (MNE's header read, without the
    samples, puts the ``.set``'s own path there)."""
    name = eeg.get("data")
    if not isinstance(name, str) or name in (str(path), Path(path).name):
        return None
    return name


def referenced_files(path: str | Path) -> list[tuple[str, str]]:
    """``[(field, name)]``: every file the recording ``path`` names besides itself, as the
    file writes it (the reader joins it to the recording's folder; an absolute name, or one
    with ``..``, goes elsewhere)."""
    from eeg.io.suffixes import recording_suffix

    path = Path(path)
    suffix = recording_suffix(path)
    if suffix == ".vhdr":
        names = brainvision_references(path)
        return [(field, value) for field, value in names.items() if value is not None]
    if suffix in (".fif", ".fif.gz"):
        return [("the next part of a split FIF file", name) for name in fif_references(path)]
    if suffix == ".set":
        name = eeglab_data_name(path, eeglab_header(path))
        return [] if name is None else [("EEG.data", name)]
    return []


def plain_name(name: str, itself: Path) -> bool:
    """Whether ``name`` names a file directly beside ``itself`` (and not ``itself``): a bare
    file name, judged on the text alone. Nothing outside the folder is looked at, so the
    verdict cannot depend on what exists there, and it is the same wherever the folder is
    (``/x`` is refused even where the folder is ``/``)."""
    return (
        name not in ("", ".", "..")
        and "/" not in name
        and os.sep not in name
        and "\0" not in name
        and name == name.strip()
        and name != itself.name
    )


def check_references(path: str | Path) -> None:
    """Refuse a recording that names any file but a bare name beside it.

    Raises
    ------
    RecordingError
        :data:`REFERENCE_OUTSIDE` for the first such reference; the message is the same
        whether the named file exists, is missing, or is unreadable.
    """
    path = Path(path)
    for field, name in referenced_files(path):
        if not plain_name(name, path):
            raise RecordingError(path, REFERENCE_OUTSIDE.format(field=field))
