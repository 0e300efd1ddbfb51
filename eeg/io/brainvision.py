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
from eeg.io.base import RecordingError, annotation_onsets, validate_raw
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


def _escape(text: str) -> str:
    if "\n" in text or "\r" in text:
        raise ValueError(f"marker {text!r} contains a line break")
    return text.replace(",", r"\1")


def write_brainvision(path: str | Path, raw, *, overwrite: bool = False) -> Path:
    """Write ``<name>.vhdr``, ``<name>.vmrk``, ``<name>.eeg``; returns the ``.vhdr`` path.

    EEG channels only (volts in ``raw`` are written as float32 µV, resolution 1).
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
    data = raw.get_data(picks=picks)
    if not np.isfinite(data).all():
        raise RecordingError(path, "cannot write NaN/infinite samples")
    names = [raw.ch_names[i] for i in picks]
    sfreq = float(raw.info["sfreq"])
    (data.T * 1e6).astype("<f4").tofile(eeg)
    lines = [
        "Brain Vision Data Exchange Header File Version 1.0",
        "; Data written by ErrP Lab (eeg.io.brainvision)",
        "",
        "[Common Infos]",
        "Codepage=UTF-8",
        f"DataFile={eeg.name}",
        f"MarkerFile={vmrk.name}",
        "DataFormat=BINARY",
        "DataOrientation=MULTIPLEXED",
        f"NumberOfChannels={len(names)}",
        f"SamplingInterval={1e6 / sfreq:.10g}",
        "",
        "[Binary Infos]",
        "BinaryFormat=IEEE_FLOAT_32",
        "",
        "[Channel Infos]",
        "; Each entry: Ch<Channel number>=<Name>,<Reference channel name>,",
        '; <Resolution in "Unit">,<Unit>',
    ]
    lines += [f"Ch{i + 1}={_escape(n)},,1,µV" for i, n in enumerate(names)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    meas = raw.info["meas_date"]
    stamp = meas.strftime("%Y%m%d%H%M%S%f") if meas is not None else "00000000000000000000"
    mk = [
        "Brain Vision Data Exchange Marker File, Version 1.0",
        "",
        "[Common Infos]",
        "Codepage=UTF-8",
        f"DataFile={eeg.name}",
        "",
        "[Marker Infos]",
        "; Each entry: Mk<Marker number>=<Type>,<Description>,<Position in data points>,",
        "; <Size in data points>, <Channel number (0 = marker is related to all channels)>",
        f"Mk1=New Segment,,1,1,0,{stamp}",
    ]
    onsets = annotation_onsets(raw)
    for k, (onset, d) in enumerate(zip(onsets, raw.annotations.description, strict=True), start=2):
        pos = int(round(onset * sfreq)) + 1
        mk.append(f"Mk{k}=Comment,{_escape(d)},{pos},1,0")
    vmrk.write_text("\n".join(mk) + "\n", encoding="utf-8")
    return path
