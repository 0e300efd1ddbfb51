"""EDF, EDF+, BDF and BDF+ files, and GDF (read with MNE; EDF+ written with edfio via MNE's
export).

EDF stores 16-bit (BDF 24-bit) integers with a per-channel physical range; annotations are
the EDF+ "EDF Annotations" signal (TALs) and carry the SAP marker texts as they are. A
BioSemi BDF keeps its triggers in the ``Status`` channel (a stim channel; its codes are read
by :mod:`eeg.events`). GDF (1.x and 2.x) holds its samples in typed records and its events in
a table after them, read by MNE as annotations named by their numeric type (``"768"``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from eeg.io._common import UNIT_SCALE, check_exists, check_no_dropped_annotations, wrap_errors
from eeg.io.base import RecordingError, validate_raw

__all__ = ["read_edf", "read_gdf", "write_edf"]


def _check_header(path: Path) -> None:
    """Validate the fixed header and that the file holds every declared data record."""
    with open(path, "rb") as f:
        head = f.read(256)
        if len(head) < 256:
            raise RecordingError(path, "truncated header (shorter than 256 bytes)")
        version = head[0:8]
        if version not in (b"0       ", b"\xffBIOSEMI"):
            raise RecordingError(path, f"not an EDF/BDF file (version field {version!r})")
        try:
            header_bytes = int(head[184:192].decode("ascii").strip())
            n_records = int(head[236:244].decode("ascii").strip())
            n_signals = int(head[252:256].decode("ascii").strip())
        except ValueError:
            raise RecordingError(path, "malformed fixed header fields") from None
        if n_signals <= 0:
            raise RecordingError(path, f"header declares {n_signals} signals")
        f.seek(256 + n_signals * 216)
        raw_ns = f.read(n_signals * 8)
        if len(raw_ns) < n_signals * 8:
            raise RecordingError(path, "truncated signal header")
        try:
            samples = [
                int(raw_ns[i * 8 : (i + 1) * 8].decode("ascii").strip()) for i in range(n_signals)
            ]
        except ValueError:
            raise RecordingError(path, "malformed samples-per-record fields") from None
    width = 3 if version == b"\xffBIOSEMI" else 2
    record = sum(samples) * width
    size = path.stat().st_size
    if n_records > 0 and size < header_bytes + n_records * record:
        have = (size - header_bytes) / record if record else 0
        raise RecordingError(
            path,
            f"truncated: header declares {n_records} data records, the file holds {have:.2f}",
        )
    if n_records > 0 and size > header_bytes + n_records * record:
        # what is left would never be read: the header's record count or samples per
        # record lie (a BDF of 256 samples a second declared as 100 reads as noise)
        extra = (size - header_bytes) / record
        raise RecordingError(
            path,
            f"the file holds {extra:.2f} data records of the size the header declares, not "
            f"{n_records}: its record count or samples per record are wrong",
        )


def read_edf(path: str | Path, *, require_markers: bool = False):
    """Read an EDF/EDF+/BDF/BDF+ file (by extension ``.edf`` / ``.bdf``) and validate it.

    Checks beyond :func:`eeg.io.validate_raw`: the header is EDF/BDF, the file holds every
    declared data record (not truncated), and every EEG channel's physical dimension is a
    voltage (MNE converts V/mV/uV/nV to volts). The padding that MNE's EDF export adds to
    complete the last record (marked ``BAD_ACQ_SKIP`` up to the end) is cropped away.

    Returns
    -------
    raw : mne.io.Raw
        Preloaded, volts, annotations as in the file.
    """
    import mne

    path = check_exists(path)
    _check_header(path)
    suffix = path.suffix.lower()
    reader = {".edf": mne.io.read_raw_edf, ".bdf": mne.io.read_raw_bdf}.get(suffix)
    if reader is None:
        raise RecordingError(path, f"expected .edf or .bdf, got {suffix!r}")
    with wrap_errors(path, "EDF/BDF"):
        raw = reader(path, preload=True, verbose="error")
        check_no_dropped_annotations(raw, path)
    _drop_padding(raw)
    units = getattr(raw, "_orig_units", {}) or {}
    eeg = mne.pick_types(raw.info, eeg=True, exclude=[])
    bad = {
        raw.ch_names[i]: units.get(raw.ch_names[i])
        for i in eeg
        if units.get(raw.ch_names[i]) not in UNIT_SCALE
    }
    if bad:
        name, unit = next(iter(bad.items()))
        raise RecordingError(
            path, f"{len(bad)} EEG channel(s) without a voltage unit, e.g. {name!r}: {unit!r}"
        )
    return validate_raw(raw, path, require_markers=require_markers)


MAX_GDF_EVENTS = 1_000_000


def _gdf_layout(path: Path) -> tuple[int, int, int]:
    """``(header bytes, declared records, bytes per record)`` from the fixed and variable
    header (the same offsets in GDF 1.x and 2.x), before any parser trusts them."""
    from mne.io.edf.edf import GDFTYPE_BYTE

    with open(path, "rb") as f:
        head = f.read(256)
        if len(head) < 256 or not head.startswith(b"GDF "):
            raise RecordingError(path, "not a GDF file (no 256-byte header starting 'GDF ')")
        try:
            version = float(head[4:8].decode("ascii"))
        except ValueError:
            raise RecordingError(path, f"not a GDF file (version field {head[:8]!r})") from None
        if version < 1.9:
            header_bytes = int.from_bytes(head[184:192], "little", signed=True)
        else:
            header_bytes = 256 * int.from_bytes(head[184:186], "little")
        n_records = int.from_bytes(head[236:244], "little", signed=True)
        n_signals = int.from_bytes(head[252:254], "little")
        if not 0 < n_signals <= 4096:
            raise RecordingError(path, f"the header declares {n_signals} signals")
        if header_bytes != 256 * (n_signals + 1) and version < 1.9:
            raise RecordingError(
                path, f"the header length {header_bytes} does not fit {n_signals} signals"
            )
        f.seek(256 + 216 * n_signals)  # samples per record, then data types
        fields = f.read(8 * n_signals)
    if len(fields) < 8 * n_signals:
        raise RecordingError(path, "truncated signal header")
    samples = np.frombuffer(fields[: 4 * n_signals], "<i4")
    types = np.frombuffer(fields[4 * n_signals :], "<i4")
    if np.any(samples <= 0) or not all(0 < int(t) < len(GDFTYPE_BYTE) and GDFTYPE_BYTE[int(t)]
                                       for t in types):  # fmt: skip
        raise RecordingError(
            path, "the signal header's samples per record or data types are invalid"
        )
    record = int(sum(int(n) * GDFTYPE_BYTE[int(t)] for n, t in zip(samples, types, strict=True)))
    return header_bytes, n_records, record


def _check_gdf_header(path: Path) -> None:
    """Every declared record present, nothing after the records but the event table, and
    every event on a sample of the data (the table lies after the records, so a header that
    understates them makes samples read as events, or hides the table)."""
    from mne.io.edf.edf import _read_gdf_header

    header_bytes, n_records, record = _gdf_layout(path)
    if n_records <= 0:
        raise RecordingError(path, f"the header declares {n_records} data records")
    size = path.stat().st_size
    end = header_bytes + n_records * record
    if size < end:
        have = (size - header_bytes) / record
        raise RecordingError(
            path,
            f"truncated: header declares {n_records} data records, the file holds {have:.2f}",
        )
    with wrap_errors(path, "GDF"):
        info = _read_gdf_header(str(path), (), None)
    events = info.get("events")
    n_events = int(events[0]) if events is not None else 0
    if n_events > MAX_GDF_EVENTS:
        raise RecordingError(path, f"the event table declares {n_events} events")
    # an event table is 8 bytes and 6 (mode 1) to 12 (mode 3) per event
    if not (n_events and 8 + 6 * n_events <= size - end <= 8 + 12 * n_events) and size > end:
        raise RecordingError(
            path,
            f"{size - end} bytes after the {n_records} data records the header declares are "
            "not an event table: the header's record count is wrong",
        )
    if not n_events:
        return
    positions = np.asarray(events[1])
    n_times = n_records * int(np.max(info["n_samps"]))
    outside = (positions < 0) | (positions >= n_times)
    if outside.any():
        raise RecordingError(
            path,
            f"{int(outside.sum())} event(s) of the event table lie outside the data "
            f"(0-{n_times} samples), first at sample {int(positions[outside][0])}",
        )


def read_gdf(path: str | Path, *, require_markers: bool = False):
    """Read a GDF 1.x/2.x file (``.gdf``) and validate it.

    Checks beyond :func:`eeg.io.validate_raw`: the header is GDF, the file holds every
    declared data record, and every event lies on a sample of the data.

    Parameters
    ----------
    path : str or Path
    require_markers : bool
        Fail if the recording has no SAP marker.

    Returns
    -------
    raw : mne.io.Raw
        Preloaded, volts; one annotation per event, named by its numeric type.

    Raises
    ------
    RecordingError
        Not a GDF file, truncated, an event outside the data, or a failed validation.
    """
    import mne

    path = check_exists(path)
    if path.suffix.lower() != ".gdf":
        raise RecordingError(path, f"expected .gdf, got {path.suffix.lower()!r}")
    _check_gdf_header(path)
    with wrap_errors(path, "GDF"):
        raw = mne.io.read_raw_gdf(path, preload=True, verbose="error")
    return validate_raw(raw, path, require_markers=require_markers)


def _drop_padding(raw) -> None:
    """Crop the padding MNE's EDF export adds to fill the last data record.

    The export marks it with a ``BAD_ACQ_SKIP`` annotation that ends at the end of the data;
    those samples are not data, so they are removed together with the annotation.
    """
    ann = raw.annotations
    if not len(ann):
        return
    onsets = ann.onset - raw.first_time
    end = raw.n_times / raw.info["sfreq"]
    pads = [i for i, d in enumerate(ann.description) if d == "BAD_ACQ_SKIP"
            and abs(onsets[i] + ann.duration[i] - end) < 1.5 / raw.info["sfreq"]]  # fmt: skip
    if not pads:
        return
    i = pads[-1]
    tmax = onsets[i] - 1.0 / raw.info["sfreq"]
    if tmax <= 0:
        return
    raw.annotations.delete(i)
    raw.crop(tmax=tmax, include_tmax=True)


def _safe_text(text: str) -> str:
    if re.search(r"[\x00-\x1f]", text):
        raise ValueError(f"annotation {text!r} has control characters (not allowed in EDF+)")
    return text


def write_edf(path: str | Path, raw, *, overwrite: bool = False) -> Path:
    """Write EDF+ (16-bit, per-channel physical range from the data, annotations as TALs).

    Uses :func:`mne.export.export_raw` with edfio. 16-bit quantisation: the resolution is
    the channel's range / 65535 (about 0.01 µV for a +/-300 µV channel).
    """
    import mne

    path = Path(path)
    if path.exists() and not overwrite:
        raise RecordingError(path, "exists (pass overwrite=True)")
    for d in raw.annotations.description:
        _safe_text(d)
    data = raw.get_data()
    if not np.isfinite(data).all():
        raise RecordingError(path, "cannot write NaN/infinite samples to EDF")
    mne.export.export_raw(path, raw, fmt="edf", overwrite=overwrite, verbose="error")
    return path
