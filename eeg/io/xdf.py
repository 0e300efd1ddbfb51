"""XDF files from LabRecorder: one EEG stream plus marker streams (read with pyxdf).

The EEG stream becomes the Raw (volts); every sample of the chosen marker streams becomes an
annotation at its time stamp (string markers keep their text: SAP markers, or anything else;
numeric markers become ``code/<n>`` or, with a table, marker texts). pyxdf synchronises the
streams' clocks and de-jitters time stamps.

Checks: an EEG stream exists (or the named one), it has samples, its effective rate matches
the nominal rate (within 1 %, else pass ``sfreq="effective"``), its time stamps have no
jumps (clock resets that pyxdf could not join, lost data; ``allow_gaps=True`` places
markers by time stamp onto the sample sequence instead), declared channel units are
voltages (or ``unit=`` is given), and every marker falls inside the EEG data.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from eeg.io._common import (
    check_exists,
    codes_to_texts,
    make_raw,
    resolve_table,
    set_annotations,
    unit_scale,
)
from eeg.io.base import RecordingError, validate_raw
from eeg.markers import MarkerTable

__all__ = ["check_declared_sizes", "read_xdf"]

logger = logging.getLogger(__name__)

MAX_CHANNELS = 4096
"""Most channels a stream may declare (an EEG cap has at most a few hundred)."""
MAX_DECOMPRESSED_BYTES = 8 * 1024**3
"""Most bytes an ``.xdfz`` may expand to (a gzip bomb is refused while scanning)."""


def _varlen(f) -> int:
    width = f.read(1)
    if not width:
        raise EOFError
    size = {1: 1, 4: 4, 8: 8}.get(width[0])
    if size is None:
        raise ValueError(f"a length field of {width[0]} bytes")
    raw = f.read(size)
    if len(raw) != size:
        raise EOFError
    return int.from_bytes(raw, "little")


def check_declared_sizes(path: Path, *, max_decompressed: int = MAX_DECOMPRESSED_BYTES) -> None:
    """Refuse an XDF whose chunks declare more than they hold, before anything is allocated.

    pyxdf allocates what a ``Samples`` chunk declares (``numpy.zeros(nsamples)``, a list of
    ``nsamples x channels`` strings) before reading it: a 282-byte file declaring 60 million
    samples takes gigabytes. Every sample takes at least one byte of its chunk, every channel
    at least one byte of a sample, so a chunk declaring more samples than it has bytes, a
    stream of more than :data:`MAX_CHANNELS` channels, a chunk longer than the file, or an
    ``.xdfz`` expanding past ``max_decompressed`` is refused here.

    Raises
    ------
    RecordingError
        Naming what the file declares and what it holds.
    """
    import gzip
    import re
    import struct

    compressed = path.suffix.lower() == ".xdfz" or path.name.lower().endswith(".xdf.gz")
    size = None if compressed else path.stat().st_size
    channels: dict[int, int] = {}
    with gzip.open(path, "rb") if compressed else open(path, "rb") as f:
        try:
            if f.read(4) != b"XDF:":
                raise RecordingError(path, "not an XDF file (no 'XDF:' magic)")
            while True:
                try:
                    length = _varlen(f)
                except EOFError:
                    return
                start = f.tell()
                if size is not None and start + length > size:
                    raise RecordingError(
                        path, f"a chunk declares {length} bytes; the file has {size - start} left"
                    )
                if compressed and start + length > max_decompressed:
                    raise RecordingError(path, "the .xdfz expands past the size ErrP Lab reads")
                if length < 2:
                    raise RecordingError(path, f"a chunk of {length} bytes has no tag")
                tag = struct.unpack("<H", f.read(2))[0]
                if tag == 2 and length >= 6:
                    stream = struct.unpack("<I", f.read(4))[0]
                    xml = f.read(min(length - 6, 1 << 20)).decode("utf-8", "replace")
                    found = re.search(r"<channel_count>\s*(\d+)\s*</channel_count>", xml)
                    count = int(found.group(1)) if found else 1
                    if count > MAX_CHANNELS:
                        raise RecordingError(
                            path, f"a stream declares {count} channels (at most {MAX_CHANNELS})"
                        )
                    channels[stream] = max(count, 1)
                elif tag == 3 and length >= 6:
                    stream = struct.unpack("<I", f.read(4))[0]
                    declared = _varlen(f)
                    if declared * channels.get(stream, 1) > length:
                        raise RecordingError(
                            path,
                            f"a Samples chunk declares {declared} samples x "
                            f"{channels.get(stream, 1)} channels in {length} bytes",
                        )
                f.seek(start + length)
        except (EOFError, ValueError, OSError, struct.error) as error:
            if isinstance(error, RecordingError):
                raise
            return  # a truncated tail: pyxdf reads what is there and says what it lost


def _first(info: dict, key: str, default=None):
    v = info.get(key)
    if isinstance(v, list):
        return v[0] if v else default
    return v if v is not None else default


def _channels(info: dict) -> list[dict]:
    desc = _first(info, "desc")
    if not isinstance(desc, dict):
        return []
    chans = _first(desc, "channels")
    if not isinstance(chans, dict):
        return []
    out = []
    for ch in chans.get("channel", []) or []:
        out.append({k: _first(ch, k) for k in ("label", "unit", "type")})
    return out


def _is_marker_stream(info: dict) -> bool:
    """String streams, and numeric streams of irregular rate or of type ``Markers``."""
    if _first(info, "channel_format") == "string":
        return True
    rate = float(_first(info, "nominal_srate", 0) or 0)
    return rate == 0 or str(_first(info, "type", "")).lower() == "markers"


def read_xdf(
    path: str | Path,
    *,
    eeg_stream: str | None = None,
    marker_streams: list[str] | None = None,
    unit: str | None = None,
    sfreq: float | str = "nominal",
    allow_gaps: bool = False,
    markers: MarkerTable | str | Path | None = None,
    synchronize_clocks: bool = True,
    require_markers: bool = False,
):
    """Read an XDF recording and validate it.

    Parameters
    ----------
    eeg_stream : str or None
        Name of the EEG stream; default the only stream of type ``EEG``.
    marker_streams : list of str or None
        Names of marker streams; default every string stream and every numeric stream of
        irregular rate (nominal 0) or of type ``Markers``.
    unit : str or None
        Unit of the EEG samples when the stream does not declare channel units.
    sfreq : ``"nominal"``, ``"effective"`` or float
        Sampling rate of the Raw.
    allow_gaps : bool
        Accept jumps in the EEG time stamps.
    markers : MarkerTable, path, ``"packed"`` or None
        Table for numeric marker streams.
    synchronize_clocks : bool
        Passed to :func:`pyxdf.load_xdf`.

    Returns
    -------
    raw : mne.io.RawArray
    """
    import pyxdf

    path = check_exists(path)
    check_declared_sizes(path)
    try:
        streams, _ = pyxdf.load_xdf(str(path), synchronize_clocks=synchronize_clocks, verbose=False)
    except Exception as exc:  # pyxdf raises bare Exceptions on malformed files
        logger.info("%s: pyxdf failed: %r", path, exc)  # its text may quote file contents
        raise RecordingError(
            path, f"cannot read XDF: the file is malformed ({type(exc).__name__})"
        ) from exc
    by_name = {_first(s["info"], "name"): s for s in streams}
    if eeg_stream is None:
        eeg = [s for s in streams if str(_first(s["info"], "type", "")).upper() == "EEG"]
        if not eeg:
            names = ", ".join(f"{n!r} ({_first(s['info'], 'type')})" for n, s in by_name.items())
            raise RecordingError(
                path, f"no stream of type EEG (streams: {names}); pass eeg_stream="
            )
        if len(eeg) > 1:
            raise RecordingError(path, f"{len(eeg)} EEG streams; pass eeg_stream= to choose one")
        es = eeg[0]
    else:
        if eeg_stream not in by_name:
            raise RecordingError(
                path, f"no stream named {eeg_stream!r} (streams: {', '.join(map(repr, by_name))})"
            )
        es = by_name[eeg_stream]
    info = es["info"]
    name = _first(info, "name")
    ts = np.asarray(es["time_stamps"], dtype=float)
    x = np.asarray(es["time_series"])
    if len(ts) == 0:
        raise RecordingError(path, f"EEG stream {name!r} has no samples")
    if x.dtype.kind not in "iuf":
        raise RecordingError(
            path, f"EEG stream {name!r} is not numeric ({_first(info, 'channel_format')})"
        )
    n_ch = int(_first(info, "channel_count", x.shape[1]))
    nominal = float(_first(info, "nominal_srate", 0) or 0)
    if nominal <= 0:
        raise RecordingError(path, f"EEG stream {name!r} has no nominal sampling rate")
    effective = (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 1 and ts[-1] > ts[0] else nominal
    d = np.diff(ts)
    if len(d):
        step = float(np.median(d))
        jumps = np.flatnonzero(d > 1.5 * step)
        if len(jumps) and not allow_gaps:
            i = int(jumps[0])
            raise RecordingError(
                path,
                f"EEG time stamps jump by {d[i]:.3f} s after sample {i} ({len(jumps)} jump(s)): a "
                "clock reset or lost data; pass allow_gaps=True to place markers by time stamp",
            )
        if np.any(d <= 0):
            raise RecordingError(path, "EEG time stamps are not increasing")
        effective = 1.0 / step
    if sfreq == "nominal":
        if abs(effective - nominal) > 0.01 * nominal:
            raise RecordingError(
                path,
                f"effective sampling rate {effective:.3f} Hz differs from the nominal {nominal:g} Hz "
                "by more than 1 %; pass sfreq='effective' to use the measured rate",
            )
        fs = nominal
    elif sfreq == "effective":
        fs = float(effective)
    else:
        fs = float(sfreq)
    chans = _channels(info)
    labels = [c.get("label") for c in chans] if len(chans) == n_ch else []
    ch_names = (
        [str(lb) for lb in labels]
        if labels and all(labels)
        else [f"ch{i + 1}" for i in range(n_ch)]
    )
    units = {c.get("unit") for c in chans if c.get("unit")} if len(chans) == n_ch else set()
    if unit is None and len(units) == 1:
        unit = units.pop()
    elif unit is None and len(units) > 1:
        raise RecordingError(path, f"EEG channels declare several units {sorted(units)}")
    scale = unit_scale(unit, path)
    data = x.astype(float).T * scale

    # markers
    if marker_streams is None:
        mstreams = [s for s in streams if s is not es and _is_marker_stream(s["info"])]
    else:
        missing = [m for m in marker_streams if m not in by_name]
        if missing:
            raise RecordingError(path, f"no marker stream named {', '.join(map(repr, missing))}")
        mstreams = [by_name[m] for m in marker_streams]
    table = resolve_table(path, markers)
    onsets, texts = [], []
    for ms in mstreams:
        mts = np.asarray(ms["time_stamps"], dtype=float)
        if len(mts) == 0:
            continue
        vals = ms["time_series"]
        if _first(ms["info"], "channel_format") == "string":
            mtexts = [
                str(v[0]) if isinstance(v, list | tuple | np.ndarray) else str(v) for v in vals
            ]
        else:
            mtexts = codes_to_texts(np.asarray(vals)[:, 0], table, path, strict=False)
        # place each marker on the nearest EEG sample; it must lie within 0.75 sample
        # periods of that sample (so markers before/after the data or in a gap fail)
        idx = (
            np.clip(np.searchsorted(ts, mts), 1, len(ts) - 1)
            if len(ts) > 1
            else np.zeros(len(mts), int)
        )
        if len(ts) > 1:
            idx = np.where(np.abs(ts[idx - 1] - mts) <= np.abs(ts[idx] - mts), idx - 1, idx)
        period = 1.0 / effective
        outside = np.abs(ts[idx] - mts) > 0.75 * period
        if np.any(outside):
            k = int(np.flatnonzero(outside)[0])
            raise RecordingError(
                path,
                f"{int(outside.sum())} marker(s) of stream {_first(ms['info'], 'name')!r} lie outside "
                f"the EEG data ({ts[0]:.3f}-{ts[-1]:.3f} s) or in a gap, first {mtexts[k]!r} at "
                f"{mts[k]:.3f} s",
            )
        pos = idx
        onsets.extend((pos / fs).tolist())
        texts.extend(mtexts)
    raw = make_raw(data, fs, ch_names)
    order = np.argsort(onsets, kind="stable")
    set_annotations(raw, np.asarray(onsets)[order], [texts[i] for i in order], path)
    return validate_raw(raw, path, require_markers=require_markers)
