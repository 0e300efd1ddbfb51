"""EEGLAB (``.set``, its samples in the ``.set`` itself or in a partner ``.fdt``), read with MNE.

A ``.set`` is a MATLAB file holding the ``EEG`` structure: channel count ``nbchan``, samples
``pnts``, ``trials`` (1 for a continuous recording), the rate ``srate``, the events
(``type`` and ``latency`` in samples) and ``data``: the samples, or the *name* of a
``.fdt`` file of float32 samples (multiplexed) in the ``.set``'s folder. MNE opens whatever
that name says (``../../other/x.fdt``, ``/etc/passwd``): the name is read here with MNE's own
parser and must be a bare name beside the ``.set`` (:mod:`eeg.io.references`), and the
``.fdt`` must hold exactly the declared samples. Events become annotations named by their
``type`` as the file has them (``"S 96"``, ``"12"``, ``"target"``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eeg.io._common import check_exists, check_no_dropped_annotations, wrap_errors
from eeg.io.base import RecordingError, validate_raw

__all__ = ["read_eeglab"]

MAX_SET_BYTES = 4 * 1024**3
"""Largest ``.set`` read (a single-file ``.set`` holds its samples: hours of 64 channels)."""
MAX_CHANNELS = 4096


def _check_header(path: Path, eeg) -> Path | None:
    """The checks MNE does not make: a continuous recording of a sane shape, its data file
    beside it (a bare name) holding exactly the declared samples. Returns the ``.fdt``
    path, or None for a single-file ``.set``."""
    from eeg.io.references import REFERENCE_OUTSIDE, eeglab_data_name, plain_name

    if eeg.trials != 1:
        raise RecordingError(
            path, f"an epoched EEGLAB file ({eeg.trials} trials): a recording must be continuous"
        )
    if not 0 < eeg.nbchan <= MAX_CHANNELS:
        raise RecordingError(path, f"the header's nbchan {eeg.nbchan} is not a channel count")
    if eeg.pnts <= 0:
        raise RecordingError(path, f"the header's pnts {eeg.pnts} is not a sample count")
    name = eeglab_data_name(path, eeg)
    if name is None:
        return None
    if not plain_name(name, path):
        raise RecordingError(path, REFERENCE_OUTSIDE.format(field="EEG.data"))
    fdt = path.with_name(name)
    if not fdt.is_file():
        # MNE falls back on <name>.fdt when the named file is missing: so does this check
        fdt = path.with_suffix(".fdt")
        if not fdt.is_file():
            raise RecordingError(path, f"data file {name[:60]} is missing (the .set names it)")
    expected = eeg.nbchan * eeg.pnts * 4
    size = fdt.stat().st_size
    if size != expected:
        raise RecordingError(
            path,
            f"the data file {fdt.name[:60]} holds {size} bytes; the header declares "
            f"{eeg.nbchan} channels x {eeg.pnts} float32 samples ({expected} bytes)",
        )
    return fdt


def _check_events(path: Path, eeg, raw) -> None:
    """Every event of the ``.set`` became an annotation (MNE leaves out, silently, one whose
    latency is not a number or lies past the data)."""
    from mne.io.eeglab.eeglab import _read_annotations_eeglab

    events = eeg.get("event")
    if isinstance(events, dict):  # fields of lists (one event: of scalars)
        latency = events.get("latency", [])
        n_declared = 1 if np.isscalar(latency) else len(latency)
    else:
        n_declared = len(events) if events is not None and not np.isscalar(events) else 0
    with wrap_errors(path, "EEGLAB"):
        declared = _read_annotations_eeglab(eeg)
    onsets = np.asarray(declared.onset, dtype=float)
    bad = ~np.isfinite(onsets) | (onsets < 0) | (onsets * raw.info["sfreq"] >= raw.n_times)
    lost = max(int(bad.sum()), n_declared - len(raw.annotations))
    if lost > 0:
        raise RecordingError(
            path,
            f"{lost} of the {n_declared} events of the .set have no latency in the data "
            f"(0-{eeg.pnts} samples): not a number, or past the end",
        )


def read_eeglab(path: str | Path, *, require_markers: bool = False):
    """Read a continuous EEGLAB recording (give the ``.set``) and validate it.

    Parameters
    ----------
    path : str or Path
        The ``.set``; its ``.fdt`` (when the samples are not inside) beside it.
    require_markers : bool
        Fail if the recording has no SAP marker.

    Returns
    -------
    raw : mne.io.Raw
        Preloaded, volts; one annotation per event, named by its ``type``.

    Raises
    ------
    RecordingError
        Not a ``.set``, an epoched file, a data file named outside the folder, missing or of
        the wrong size, or any check of :func:`eeg.io.validate_raw`.
    """
    import mne

    path = check_exists(path)
    if path.suffix.lower() != ".set":
        raise RecordingError(path, "give the EEGLAB file (.set)")
    if path.stat().st_size > MAX_SET_BYTES:
        raise RecordingError(path, f"the .set is larger than {MAX_SET_BYTES // 1024**3} GiB")
    from eeg.io.references import eeglab_header

    eeg = eeglab_header(path)
    _check_header(path, eeg)
    with wrap_errors(path, "EEGLAB"):
        raw = mne.io.read_raw_eeglab(path, preload=True, verbose="error")
        check_no_dropped_annotations(raw, path)
    _check_events(path, eeg, raw)
    if raw.n_times != eeg.pnts or len(raw.ch_names) != eeg.nbchan:
        raise RecordingError(
            path,
            f"read {len(raw.ch_names)} channels x {raw.n_times} samples; the header declares "
            f"{eeg.nbchan} x {eeg.pnts}",
        )
    return validate_raw(raw, path, require_markers=require_markers)
