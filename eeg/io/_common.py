"""Helpers shared by the format modules (not public)."""

from __future__ import annotations

import functools
import logging
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from eeg.io.base import RecordingError
from eeg.markers import MarkerError, MarkerTable

logger = logging.getLogger("eeg.io")

UNIT_SCALE = {"V": 1.0, "mV": 1e-3, "uV": 1e-6, "µV": 1e-6, "μV": 1e-6, "nV": 1e-9}
"""Factors from a unit to volts (both micro signs are accepted)."""


def unit_scale(unit: str | None, path) -> float:
    if unit is None:
        raise RecordingError(
            path, "channel units are not declared in the file; pass unit='uV' (or 'V', 'mV', 'nV')"
        )
    try:
        return UNIT_SCALE[unit.strip()]
    except KeyError:
        raise RecordingError(
            path, f"unknown or non-voltage unit {unit!r} (known: {', '.join(UNIT_SCALE)})"
        ) from None


def check_exists(path) -> Path:
    path = Path(path)
    if not path.exists():
        raise RecordingError(path, "no such file")
    if not path.is_file():
        raise RecordingError(path, "not a file")
    if path.stat().st_size == 0:
        raise RecordingError(path, "empty file")
    return path


@contextmanager
def wrap_errors(path, what: str):
    """Turn a third-party reader's exception into a RecordingError naming the file.

    The problem is ErrP Lab's own sentence; the reader's text (which can quote lines of the
    file or paths) goes to :attr:`RecordingError.detail` only.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            yield
    except RecordingError:
        raise
    except (MarkerError, ValueError, OSError, RuntimeError, KeyError, IndexError, EOFError,
            TypeError, LookupError, NotImplementedError, UnicodeError) as exc:  # fmt: skip
        raise RecordingError(
            path,
            f"cannot read {what}: the file is damaged or not a {what} recording",
            detail=f"{type(exc).__name__}: {exc}",
        ) from exc


MAX_LINE_BYTES = 64 * 1024
"""Longest line a text recording (CSV) may have: 300 channels of 20 characters is 6 kB; a
60 MB single line is an attack on the parser, refused before parsing."""


def check_lines(path, *, max_line_bytes: int, max_lines: int | None = None, what="file") -> None:
    """Refuse a text file with a line longer than ``max_line_bytes`` or more than
    ``max_lines`` lines, reading it in blocks (its lines are never held)."""
    lines, current = 0, 0
    with open(path, "rb") as handle:
        while block := handle.read(1024 * 1024):
            start = 0
            while (end := block.find(b"\n", start)) != -1:
                current += end - start
                if current > max_line_bytes:
                    break
                lines, current, start = lines + 1, 0, end + 1
            else:
                current += len(block) - start
            if current > max_line_bytes:
                raise RecordingError(
                    path, f"the {what} has a line longer than {max_line_bytes} bytes"
                )
            if max_lines is not None and lines > max_lines:
                raise RecordingError(path, f"the {what} has more than {max_lines} lines")


def sidecar_path(path: Path) -> Path | None:
    """The marker code table beside ``path`` (:func:`eeg.io.suffixes.marker_sidecar`)."""
    from eeg.io.suffixes import marker_sidecar

    return marker_sidecar(path)


def resolve_table(path: Path, markers) -> MarkerTable | None:
    """``markers``: a MarkerTable, a path to one, ``"packed"``, or None (look for a side-car)."""
    if isinstance(markers, MarkerTable) or markers == "packed":
        return markers
    if markers is None:
        side = sidecar_path(path)
        return MarkerTable.read(side) if side else None
    try:
        return MarkerTable.read(markers)
    except MarkerError as exc:
        raise RecordingError(path, f"marker table: {exc}") from None


def codes_to_texts(codes, table, path, *, strict: bool) -> list[str]:
    """Map numeric event codes to marker texts.

    Codes the table lacks become ``code/<n>`` annotations (logged) or, with ``strict``,
    a RecordingError; nothing is dropped.
    """
    from eeg.markers import format_marker, unpack_sap_code

    texts: list[str] = []
    unknown: dict[int, int] = {}
    for i, c in enumerate(codes):
        c = int(c)
        if table == "packed":
            try:
                texts.append(format_marker(unpack_sap_code(c, episode=0, step=i)))
                continue
            except MarkerError:
                pass
        elif table is not None and c in table.codes:
            texts.append(table.codes[c])
            continue
        unknown[c] = unknown.get(c, 0) + 1
        texts.append(f"code/{c}")
    if unknown:
        desc = ", ".join(f"{c} (x{n})" for c, n in sorted(unknown.items()))
        if strict and table is not None:
            raise RecordingError(path, f"event code(s) not in the marker table: {desc}")
        if table is None:
            logger.warning(
                "%s: no marker table; %d event(s) kept as code/<n>: %s",
                path,
                sum(unknown.values()),
                desc,
            )
        else:
            logger.warning(
                "%s: event code(s) not in the marker table kept as code/<n>: %s", path, desc
            )
    return texts


@functools.lru_cache(maxsize=1)
def _standard_positions() -> dict:
    """:func:`eeg.montages.standard_positions`, read once per process (a reader confined to an
    upload's folder cannot open MNE's template file later; callers only read the dict)."""
    from eeg.montages import standard_positions

    return standard_positions()


def make_raw(
    data_volts: np.ndarray, sfreq: float, ch_names: list[str], *, set_positions: bool = True
):
    """A RawArray of EEG channels; 10-20 names get positions from the standard template."""
    import mne

    info = mne.create_info(list(ch_names), float(sfreq), ch_types="eeg")
    raw = mne.io.RawArray(np.asarray(data_volts, dtype=float), info, verbose="error")
    if set_positions:
        pos = _standard_positions()
        known = {n: pos[n] for n in ch_names if n in pos}
        if known:
            montage = mne.channels.make_dig_montage(ch_pos=known, coord_frame="head")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                raw.set_montage(montage, on_missing="ignore", verbose="error")
    return raw


def check_no_dropped_annotations(raw, path, source=None) -> None:
    """Fail when the file holds annotations that MNE left out of ``raw`` (outside the data).

    MNE omits out-of-range annotations with only a warning; a marker must never vanish.
    """
    import mne

    try:
        in_file = mne.read_annotations(source or path)
    except Exception:  # noqa: BLE001 - formats without separate annotations: nothing to compare
        return
    lost = len(in_file) - len(raw.annotations)
    if lost > 0:
        end = raw.n_times / raw.info["sfreq"]
        have = set(
            zip(np.round(raw.annotations.onset, 4), raw.annotations.description, strict=True)
        )
        missing = [(o, d) for o, d in zip(np.round(in_file.onset, 4), in_file.description, strict=True)
                   if (o, d) not in have]  # fmt: skip
        first = f", first {missing[0][1]!r} at {missing[0][0]:.3f} s" if missing else ""
        raise RecordingError(path, f"{lost} marker(s) lie outside the data (0-{end:.3f} s){first}")


def set_annotations(raw, onsets, texts, path) -> None:
    """Set annotations, failing (instead of MNE's silent omission) when one lies outside."""
    import mne

    onsets = np.asarray(onsets, dtype=float)
    end = raw.n_times / raw.info["sfreq"]
    outside = (onsets < 0) | (onsets > end)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise RecordingError(
            path,
            f"{int(outside.sum())} marker(s) lie outside the data (0-{end:.3f} s), first "
            f"{texts[i]!r} at {onsets[i]:.3f} s",
        )
    raw.set_annotations(
        mne.Annotations(onsets, np.zeros(len(onsets)), list(texts)), verbose="error"
    )


def check_regular(
    times: np.ndarray, sfreq: float, path, *, tolerance: float = 0.5, what="samples"
) -> None:
    """Fail on gaps / jumps in a time column (steps off by more than ``tolerance`` samples)."""
    if len(times) < 2:
        return
    d = np.diff(times) * sfreq
    bad = np.flatnonzero(np.abs(d - 1.0) > tolerance)
    if len(bad):
        i = int(bad[0])
        raise RecordingError(
            path,
            f"{len(bad)} irregular step(s) in the {what}' time stamps (first after sample {i}: "
            f"{(times[i + 1] - times[i]):.6g} s instead of {1 / sfreq:.6g} s): lost data or a "
            "clock jump",
        )
