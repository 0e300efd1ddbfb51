"""EDF, EDF+, BDF and BDF+ files (read with MNE; EDF+ written with edfio via MNE's export).

EDF stores 16-bit (BDF 24-bit) integers with a per-channel physical range; annotations are
the EDF+ "EDF Annotations" signal (TALs) and carry the SAP marker texts as they are.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from eeg.io._common import UNIT_SCALE, check_exists, check_no_dropped_annotations, wrap_errors
from eeg.io.base import RecordingError, validate_raw

__all__ = ["read_edf", "write_edf"]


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
