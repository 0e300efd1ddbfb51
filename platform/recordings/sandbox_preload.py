"""Imported by the upload readers' forkserver (:mod:`recordings.sandbox`): imports every
reader and exercises each format once, so that a child confined to an upload's folder finds
every module, lazily loaded submodule and data file it needs already in memory.

MNE loads its submodules lazily and reads some data files on use (montage templates); a
confined child cannot open them any more. Rather than let the child read the Python
installation, the forkserver reads a tiny recording of every format (written here, in a
temporary folder) through the very code an upload goes through, then forks confined
children from that state. No Django here: the forkserver is a plain Python process.
"""

from __future__ import annotations

import contextlib
import logging
import tempfile
import warnings
from pathlib import Path

logger = logging.getLogger(__name__)


def _modules() -> None:
    import csv  # noqa: F401
    import encodings.utf_8_sig  # noqa: F401 - BIDS tables are read with it (a BOM is allowed)
    import gzip  # noqa: F401
    import json  # noqa: F401

    import mne
    import numpy  # noqa: F401
    import pymatreader  # noqa: F401 - EEGLAB's .set (MNE imports it on use)
    import pyxdf  # noqa: F401
    import scipy.io  # noqa: F401
    import scipy.signal  # noqa: F401

    import eeg.io  # noqa: F401
    import eeg.io.bids_dataset  # noqa: F401 - a BIDS recording's events/channels tables
    import eeg.io.references  # noqa: F401
    import eeg.preprocessing  # noqa: F401
    import recordings.analysis  # noqa: F401

    for name in ("brainvision", "edf", "fiff", "eeglab"):
        getattr(mne.io, name, None)
    from mne._fiff import constants, open, tag, tree  # noqa: F401
    from mne.io.brainvision import brainvision  # noqa: F401
    from mne.io.edf import edf  # noqa: F401
    from mne.io.eeglab import _eeglab, eeglab  # noqa: F401
    from mne.io.fiff import raw  # noqa: F401


def _exercise_formats() -> None:
    """Write a few seconds of simulated session in every format and read each back through
    :func:`eeg.io.read_recording` and :func:`recordings.analysis.upload_summary`."""
    import gzip
    import json
    import zipfile

    import mne

    from eeg.io import read_recording, write_recording
    from eeg.io.references import check_references
    from eeg.io.suffixes import MARKER_SIDECARS
    from eeg.markers import MarkerTable
    from eeg.simulate import cohort, simulate_session
    from recordings.analysis import _montage_positions, upload_summary

    mne.set_log_level("ERROR")  # this process's own warm-up reads
    _montage_positions()
    raw = simulate_session(cohort(1)[0], "maze", 4, seed=0, pause=1.0)
    with tempfile.TemporaryDirectory(prefix="errp-preload-") as folder:
        folder = Path(folder)
        written = []
        for fmt, name in (("fif", "s_raw.fif"), ("edf", "s.edf"), ("brainvision", "s.vhdr"),
                          ("openvibe", "o.csv"), ("brainflow", "b.csv")):  # fmt: skip
            try:
                written.append(write_recording(folder / name, raw, fmt, overwrite=True))
            except Exception as error:  # noqa: BLE001 - a format that cannot be warmed up
                logger.info("preload: writing %s failed: %r", fmt, error)
        gz = folder / "z_raw.fif.gz"
        gz.write_bytes(gzip.compress((folder / "s_raw.fif").read_bytes()))
        written.append(gz)
        table = folder / ("t" + MARKER_SIDECARS[0])
        table.write_text(json.dumps({"1": "x"}))
        for path in written:
            try:
                check_references(path)
                upload_summary(read_recording(path))
            except Exception as error:  # noqa: BLE001 - e.g. a CSV without its code table
                logger.debug("preload: reading %s: %r", path.name, error)
        with zipfile.ZipFile(folder / "x.zip", "w") as archive:
            archive.writestr("x", b"x")
        with contextlib.suppress(Exception):  # only the import path matters
            MarkerTable.read(table)
    _exercise_xdf()
    _exercise_eeglab_and_gdf()


def _exercise_eeglab_and_gdf() -> None:
    """EEGLAB (a single-file ``.set`` and one with its ``.fdt``) and GDF files built here (no
    writer of ErrP Lab's writes them), read through :func:`eeg.io.read_recording`."""
    import struct

    import numpy as np
    import scipy.io

    from eeg.io import read_recording

    n_ch, n, sfreq = 2, 512, 256
    samples = np.zeros((n_ch, n), dtype="<f4")
    fields = {
        "setname": "x", "nbchan": float(n_ch), "pnts": float(n), "trials": 1.0,
        "srate": float(sfreq), "xmin": 0.0, "xmax": (n - 1) / sfreq, "ref": "common",
        "icawinv": np.zeros((0, 0)), "icasphere": np.zeros((0, 0)),
        "icaweights": np.zeros((0, 0)),
        "chanlocs": np.array([(f"C{i}",) for i in range(n_ch)], dtype=[("labels", "O")]),
        "event": np.array([("1", 10.0, 0.0)],
                          dtype=[("type", "O"), ("latency", "f8"), ("duration", "f8")]),
    }  # fmt: skip
    # a GDF 1.25: one int16 record per second, a mode-1 event table of one event
    head = b"GDF 1.25" + b" " * 160 + b"20240101120000" + b"00" + struct.pack("<q", 256 * 3)
    head += b"\0" * 44 + struct.pack("<qIII", n // sfreq, 1, 1, n_ch)
    var = b"".join((b"C%d" % i).ljust(16) for i in range(n_ch)) + b" " * 80 * n_ch
    var += b"uV".ljust(8) * n_ch + struct.pack(f"<{2 * n_ch}d", *[-1.0] * n_ch, *[1.0] * n_ch)
    var += struct.pack(f"<{2 * n_ch}q", *[-32767] * n_ch, *[32767] * n_ch) + b" " * 80 * n_ch
    var += struct.pack(f"<{2 * n_ch}i", *[sfreq] * n_ch, *[3] * n_ch) + b"\0" * 32 * n_ch
    table = bytes([1]) + sfreq.to_bytes(3, "little") + struct.pack("<IIH", 1, 11, 1)
    gdf = head + var + b"\0" * (2 * n_ch * n) + table
    with tempfile.TemporaryDirectory(prefix="errp-preload-") as folder:
        folder = Path(folder)
        scipy.io.savemat(folder / "single.set", {**fields, "data": samples}, appendmat=False)
        scipy.io.savemat(folder / "split.set", {**fields, "data": "split.fdt"}, appendmat=False)
        samples.T.tofile(folder / "split.fdt")
        (folder / "x.gdf").write_bytes(gdf)
        # the same as a BIDS recording with its events and channels tables
        (folder / "sub-x_task-y_eeg.gdf").write_bytes(gdf)
        (folder / "sub-x_task-y_events.tsv").write_text("onset\ttrial_type\n0.5\ta\n")
        (folder / "sub-x_task-y_channels.tsv").write_text("name\ttype\nC0\tEEG\nC1\tEEG\n")
        for name in ("single.set", "split.set", "x.gdf", "sub-x_task-y_eeg.gdf"):
            try:
                read_recording(folder / name)
            except Exception as error:  # noqa: BLE001 - only the imports matter
                logger.debug("preload: reading %s: %r", name, error)


def _exercise_xdf() -> None:
    """pyxdf on a minimal file built here (one numeric stream, one marker stream)."""
    import struct

    from eeg.io import read_recording

    def chunk(tag: int, content: bytes) -> bytes:
        body = struct.pack("<H", tag) + content
        return bytes([4]) + struct.pack("<I", len(body)) + body

    header = b"<?xml version='1.0'?><info><version>1.0</version></info>"
    eeg_info = (
        b"<?xml version='1.0'?><info><name>eeg</name><type>EEG</type><channel_count>1"
        b"</channel_count><nominal_srate>10</nominal_srate><channel_format>float32"
        b"</channel_format></info>"
    )
    sid = struct.pack("<I", 1)
    samples = b"".join(bytes([8]) + struct.pack("<d", i / 10) + struct.pack("<f", 0.0)
                       for i in range(20))  # fmt: skip
    data = bytes([1, 20]) + samples
    content = b"XDF:" + chunk(1, header) + chunk(2, sid + eeg_info) + chunk(3, sid + data)
    with tempfile.TemporaryDirectory(prefix="errp-preload-") as folder:
        path = Path(folder) / "x.xdf"
        path.write_bytes(content)
        try:
            read_recording(path, unit="uV")
        except Exception as error:  # noqa: BLE001 - no marker stream: only the imports matter
            logger.debug("preload: reading xdf: %r", error)


logging.getLogger("mne").setLevel(logging.ERROR)  # this process's own warm-up reads
logging.getLogger("pyxdf").setLevel(logging.ERROR)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    _modules()
    try:
        _exercise_formats()
    except Exception as error:  # noqa: BLE001 - a child then finds out what is missing
        logger.warning("upload reader preload incomplete: %r", error)
