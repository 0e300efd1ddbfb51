"""BrainFlow's ``DataFilter.write_file`` CSV (what ``errp rig`` records from OpenBCI boards).

The file is tab-separated, one line per sample, one column per *board row* (package
counter, EEG channels in µV, accelerometer, ..., timestamp in Unix seconds, marker), no
header; which column is what comes from ``BoardShim.get_board_descr(board_id)``. The marker
row is 0 except on samples where ``board.insert_marker(code)`` was called; a side-car
:class:`eeg.markers.MarkerTable` (``<name>.markers.json`` / ``.tsv``) maps codes to SAP
marker texts.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from eeg.io._common import check_exists, codes_to_texts, make_raw, resolve_table, set_annotations
from eeg.io.base import RecordingError, annotation_onsets, validate_raw
from eeg.io.suffixes import MARKER_SIDECARS
from eeg.markers import MarkerTable

__all__ = ["board_description", "read_brainflow_csv", "write_brainflow_csv"]

logger = logging.getLogger(__name__)


def board_description(board: int | str) -> tuple[int, dict]:
    """``(board_id, description)`` for a BrainFlow board id or name (``"CYTON_DAISY_BOARD"``)."""
    from brainflow.board_shim import BoardIds, BoardShim

    if isinstance(board, str):
        try:
            board_id = BoardIds[board.upper()].value
        except KeyError:
            raise ValueError(f"unknown BrainFlow board {board!r}") from None
    else:
        board_id = int(board)
    BoardShim.disable_board_logger()
    return board_id, BoardShim.get_board_descr(board_id)


def read_brainflow_csv(
    path: str | Path,
    *,
    board: int | str = "CYTON_DAISY_BOARD",
    markers: MarkerTable | str | Path | None = None,
    ch_names: list[str] | None = None,
    strict_codes: bool = True,
    allow_lost_packets: bool = False,
    require_markers: bool = False,
):
    """Read a BrainFlow CSV and validate it.

    Parameters
    ----------
    path : str or Path
    board : int or str
        The board that recorded it (its row layout and sampling rate).
    markers : MarkerTable, path, ``"packed"`` or None
        The code table; None looks for the side-car ``<name>.markers.json`` / ``.tsv``.
        Without any table, codes are kept as ``code/<n>`` annotations (logged).
    ch_names : list of str or None
        EEG channel names; default the board's ``eeg_names`` (OpenBCI's defaults) or, for the
        Cyton boards, the montages of :mod:`eeg.montages`.
    strict_codes : bool
        With a table, fail on a code the table lacks (default) instead of keeping it as
        ``code/<n>``.
    allow_lost_packets : bool
        Accept jumps of the package counter (lost radio packets) instead of failing.

    Returns
    -------
    raw : mne.io.RawArray
        EEG channels in volts at the board's nominal rate; SAP annotations at the samples
        of the marker row.
    """
    from eeg.io._common import MAX_LINE_BYTES, check_lines
    from eeg.montages import MONTAGES

    path = check_exists(path)
    board_id, descr = board_description(board)
    check_lines(path, max_line_bytes=MAX_LINE_BYTES, what="BrainFlow CSV")
    try:
        data = np.loadtxt(path, delimiter="\t", ndmin=2, dtype=float)
    except ValueError as exc:
        raise RecordingError(
            path,
            "not a BrainFlow CSV: a line holds something other than tab-separated numbers",
            detail=str(exc),
        ) from None
    if data.shape[1] != descr["num_rows"]:
        raise RecordingError(
            path,
            f"{data.shape[1]} columns, but board {descr.get('name', board_id)} writes "
            f"{descr['num_rows']} (wrong board, or a truncated last line)",
        )
    data = data.T
    sfreq = float(descr["sampling_rate"])
    eeg_rows = list(descr["eeg_channels"])
    if ch_names is None:
        by_board = {m.board: m for m in MONTAGES.values()}
        name = next((k for k, v in _board_names().items() if v == board_id), None)
        if name in by_board and by_board[name].n_channels == len(eeg_rows):
            ch_names = list(by_board[name].ch_names)
        else:
            ch_names = (
                descr.get("eeg_names", "").split(",")
                if descr.get("eeg_names")
                else [f"EEG{i + 1}" for i in range(len(eeg_rows))]
            )
    if len(ch_names) != len(eeg_rows):
        raise RecordingError(path, f"{len(ch_names)} channel names for {len(eeg_rows)} EEG rows")
    n = data.shape[1]
    # package counter: detect lost packets
    pkg = data[descr["package_num_channel"]]
    if n > 2 and not allow_lost_packets:
        step = np.mod(np.diff(pkg), 256)
        vals, counts = np.unique(step, return_counts=True)
        expected = vals[np.argmax(counts)]
        lost = np.flatnonzero(step != expected)
        if len(lost):
            raise RecordingError(
                path,
                f"{len(lost)} package-counter jump(s) (lost packets), first after sample "
                f"{int(lost[0])}; pass allow_lost_packets=True to accept",
            )
    ts = data[descr["timestamp_channel"]]
    if n > 1:
        if np.any(np.diff(ts) < 0):
            raise RecordingError(path, "timestamps go backwards")
        eff = (n - 1) / (ts[-1] - ts[0]) if ts[-1] > ts[0] else float("inf")
        if not 0.8 * sfreq <= eff <= 1.25 * sfreq:
            raise RecordingError(
                path,
                f"timestamps give {eff:.1f} Hz, the board's rate is {sfreq:g} Hz (wrong board?)",
            )
    marker_row = data[descr["marker_channel"]]
    idx = np.flatnonzero(marker_row != 0)
    codes = marker_row[idx]
    if np.any(codes != np.round(codes)) or np.any(codes < 0):
        raise RecordingError(path, "marker row holds non-integer or negative codes")
    table = resolve_table(path, markers)
    texts = codes_to_texts(codes, table, path, strict=strict_codes)
    raw = make_raw(data[eeg_rows] * 1e-6, sfreq, ch_names)
    set_annotations(raw, idx / sfreq, texts, path)
    return validate_raw(raw, path, require_markers=require_markers)


def _board_names() -> dict[str, int]:
    from brainflow.board_shim import BoardIds

    return {b.name: b.value for b in BoardIds}


def write_brainflow_csv(
    path: str | Path,
    raw,
    *,
    board: int | str = "CYTON_DAISY_BOARD",
    table: MarkerTable | None = None,
    start_time: float = 1.7e9,
    overwrite: bool = False,
) -> tuple[Path, Path]:
    """Write a recording with BrainFlow's own ``DataFilter.write_file`` plus its side-car.

    The EEG channels of ``raw`` fill the board's EEG rows (µV); the package counter counts
    0..255, timestamps start at ``start_time`` (Unix s) at the board's rate, the marker row
    carries the codes of ``table`` (default: :meth:`MarkerTable.from_texts` of the
    annotations) and the table is written to ``<name>.markers.json``.

    Returns
    -------
    (csv_path, table_path)
    """
    import mne
    from brainflow.data_filter import DataFilter

    path = Path(path)
    side = path.with_name(path.stem + MARKER_SIDECARS[0])
    for p in (path, side):
        if p.exists() and not overwrite:
            raise RecordingError(p, "exists (pass overwrite=True)")
    board_id, descr = board_description(board)
    sfreq = float(descr["sampling_rate"])
    if abs(float(raw.info["sfreq"]) - sfreq) > 1e-6:
        raise RecordingError(
            path, f"recording is at {raw.info['sfreq']} Hz, board {descr['name']} at {sfreq} Hz"
        )
    picks = mne.pick_types(raw.info, eeg=True, exclude=[])
    if len(picks) > len(descr["eeg_channels"]):
        raise RecordingError(
            path, f"{len(picks)} EEG channels, board has {len(descr['eeg_channels'])}"
        )
    eeg = raw.get_data(picks=picks)
    n = eeg.shape[1]
    out = np.zeros((descr["num_rows"], n))
    out[descr["package_num_channel"]] = np.arange(n) % 256
    for k, row in enumerate(descr["eeg_channels"][: len(picks)]):
        out[row] = eeg[k] * 1e6
    out[descr["timestamp_channel"]] = start_time + np.arange(n) / sfreq
    texts = list(raw.annotations.description)
    table = table or MarkerTable.from_texts(texts)
    onsets = np.round(annotation_onsets(raw) * sfreq).astype(int)
    for s, t in zip(onsets, texts, strict=True):
        if out[descr["marker_channel"], s] != 0:
            raise RecordingError(
                path, f"two markers on sample {s}: BrainFlow's marker row holds one"
            )
        out[descr["marker_channel"], s] = table.code_for(t)
    DataFilter.write_file(np.ascontiguousarray(out), str(path), "w")
    table.write(side)
    return path, side
