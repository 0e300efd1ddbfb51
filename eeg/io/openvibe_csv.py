"""OpenViBE CSV exports (the "CSV File Writer" box; what the paper's rig recorded).

Format: a header ``Time:<rate>Hz,Epoch,<channel names...>,Event Id,Event Date,Event
Duration``, then one line per sample: time (s), epoch (chunk) index, the channel values,
and on lines that carry stimulations their codes, dates (s) and durations, several
stimulations on one line separated by ``:``. Lines with empty channel values carry only
stimulations. The paper's games sent each SAP as a TCP-tagging event code; a side-car
:class:`eeg.markers.MarkerTable` maps codes to marker texts (or ``markers="packed"`` for
codes made by :func:`eeg.markers.pack_sap_code`). Units: OpenViBE's OpenBCI driver writes
µV; pass ``unit`` otherwise.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from eeg.io._common import (
    check_exists,
    check_regular,
    codes_to_texts,
    make_raw,
    resolve_table,
    set_annotations,
    unit_scale,
)
from eeg.io.base import RecordingError, annotation_onsets, validate_raw
from eeg.io.suffixes import MARKER_SIDECARS
from eeg.markers import MarkerTable

__all__ = ["header_fields", "read_openvibe_csv", "write_openvibe_csv"]

_TIME_RE = re.compile(r"^Time:(\d+(?:\.\d+)?)Hz$")
_TAIL = ["Event Id", "Event Date", "Event Duration"]


def header_fields(sfreq: float, ch_names) -> list[str]:
    """The header row of an OpenViBE CSV (the one home of its shape, also for the rig's
    continuous file): ``Time:<rate>Hz``, ``Epoch``, the channels, the three event columns."""
    return [f"Time:{float(sfreq):g}Hz", "Epoch", *ch_names, *_TAIL]


def read_openvibe_csv(
    path: str | Path,
    *,
    markers: MarkerTable | str | Path | None = None,
    unit: str = "uV",
    strict_codes: bool = False,
    require_markers: bool = False,
):
    """Read an OpenViBE CSV export and validate it.

    Parameters
    ----------
    markers : MarkerTable, path, ``"packed"`` or None
        Code table; None looks for ``<name>.markers.json`` / ``.tsv``. Codes the table lacks
        (OpenViBE's own stimulations such as ``OVTK_StimulationId_ExperimentStart`` = 32769)
        are kept as ``code/<n>`` annotations and logged, or fail with ``strict_codes``.
    unit : str
        Unit of the signal values (``"uV"`` for the OpenBCI driver).

    Returns
    -------
    raw : mne.io.RawArray
    """
    from eeg.io._common import MAX_LINE_BYTES, check_lines

    path = check_exists(path)
    scale = unit_scale(unit, path)
    check_lines(path, max_line_bytes=MAX_LINE_BYTES, what="OpenViBE CSV")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = csv.reader(f)  # streamed: the samples go to flat float arrays
            sfreq, ch_names, times, values, events = _parse_rows(rows, path)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise RecordingError(
            path,
            "not an OpenViBE CSV: the file is not UTF-8 comma-separated text",
            detail=str(exc),
        ) from None
    n_ch = len(ch_names)
    if len(times) < 2:
        raise RecordingError(path, f"only {len(times)} sample line(s)")
    times_a = np.frombuffer(times, dtype=float)
    check_regular(times_a, sfreq, path)
    data = np.frombuffer(values, dtype=float).reshape(len(times), n_ch).T * scale
    t0 = times_a[0]
    table = resolve_table(path, markers)
    events.sort()
    texts = codes_to_texts([c for _, c in events], table, path, strict=strict_codes)
    onsets = np.array([d - t0 for d, _ in events])
    raw = make_raw(data, sfreq, ch_names)
    set_annotations(raw, onsets, texts, path)
    return validate_raw(raw, path, require_markers=require_markers)


def _parse_rows(rows, path):
    """``(sfreq, ch_names, times, values, events)`` of an OpenViBE CSV's rows: times and
    values as flat ``array('d')`` (8 bytes a sample, not a Python float in a list each),
    events as ``(date, code)``."""
    from array import array

    header = [h.strip() for h in next(rows, [])]
    if not header:
        raise RecordingError(path, "empty file")
    m = _TIME_RE.match(header[0])
    if not m or len(header) < 6 or header[1] != "Epoch" or header[-3:] != _TAIL:
        raise RecordingError(
            path,
            "not an OpenViBE CSV: header must be 'Time:<rate>Hz,Epoch,<channels...>,Event Id,"
            "Event Date,Event Duration'",
        )
    sfreq = float(m.group(1))
    if not 0 < sfreq <= 100_000:
        raise RecordingError(path, f"the header's sampling rate {m.group(1)} Hz is not a rate")
    ch_names = header[2:-3]
    n_ch = len(ch_names)
    times, values, events = array("d"), array("d"), []
    for lineno, row in enumerate(rows, start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise RecordingError(
                path, f"line {lineno} has {len(row)} fields, the header {len(header)} (truncated?)"
            )
        sig = row[2 : 2 + n_ch]
        if any(v.strip() for v in sig):
            try:
                values.extend([float(v) for v in sig])
                times.append(float(row[0]))
            except ValueError:
                raise RecordingError(path, f"line {lineno}: non-numeric sample") from None
        ids, dates, durs = (row[-3].strip(), row[-2].strip(), row[-1].strip())
        if ids:
            id_list, date_list = ids.split(":"), dates.split(":")
            if len(id_list) != len(date_list) or (durs and len(durs.split(":")) != len(id_list)):
                raise RecordingError(path, f"line {lineno}: Event Id/Date/Duration counts differ")
            for c, d in zip(id_list, date_list, strict=True):
                try:
                    events.append((float(d), int(c)))
                except ValueError:
                    raise RecordingError(
                        path, f"line {lineno}: an event code or date is not a number"
                    ) from None
    return sfreq, ch_names, times, values, events


def write_openvibe_csv(
    path: str | Path,
    raw,
    *,
    table: MarkerTable | None = None,
    epoch_size: int = 32,
    overwrite: bool = False,
) -> tuple[Path, Path]:
    """Write a recording in OpenViBE's CSV layout (µV) plus its ``.markers.json`` side-car.

    Each annotation becomes a stimulation on the line of its sample; ``epoch_size`` samples
    make one OpenViBE chunk (the ``Epoch`` column).
    """
    import mne

    path = Path(path)
    side = path.with_name(path.stem + MARKER_SIDECARS[0])
    for p in (path, side):
        if p.exists() and not overwrite:
            raise RecordingError(p, "exists (pass overwrite=True)")
    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    names = [raw.ch_names[i] for i in picks]
    data = raw.get_data(picks=picks) * 1e6
    sfreq = float(raw.info["sfreq"])
    texts = list(raw.annotations.description)
    table = table or MarkerTable.from_texts(texts)
    onsets = annotation_onsets(raw)
    by_sample: dict[int, list[tuple[int, float]]] = {}
    for t, text in zip(onsets, texts, strict=True):
        by_sample.setdefault(int(round(t * sfreq)), []).append((table.code_for(text), t))
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header_fields(sfreq, names))
        for i in range(data.shape[1]):
            ev = by_sample.get(i, [])
            w.writerow(
                [f"{i / sfreq:.6f}", i // epoch_size, *(f"{v:.6f}" for v in data[:, i]),
                 ":".join(str(c) for c, _ in ev), ":".join(f"{t:.6f}" for _, t in ev),
                 ":".join("0" for _ in ev)]
            )  # fmt: skip
    table.write(side)
    return path, side
