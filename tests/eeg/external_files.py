"""Recording files of other labs' formats, built here byte by byte or with MNE's / eeglabio's
writers, with events that are not ErrP Lab markers (numeric triggers, ``S 96``, plain names).

Every builder takes the samples in volts ``(n_channels, n_times)``, the rate, channel names and
events as ``(sample, code or name)``; the hostile tests change single fields afterwards.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np


def signals(n_channels: int = 4, sfreq: float = 256.0, seconds: float = 20.0, seed: int = 0):
    """``(data in volts, channel names)``: noise plus a 10 Hz rhythm, seeded."""
    rng = np.random.default_rng(seed)
    n = int(seconds * sfreq)
    t = np.arange(n) / sfreq
    data = rng.normal(0.0, 5e-6, (n_channels, n)) + 10e-6 * np.sin(2 * np.pi * 10 * t)
    names = ["Fz", "Cz", "Pz", "Oz", "C3", "C4", "P3", "P4"][:n_channels]
    return data, names


def events(n_times: int, sfreq: float, codes=(1, 2), n: int = 40, seed: int = 1):
    """``[(sample, code)]``: ``n`` events one second or more apart, codes drawn from ``codes``."""
    rng = np.random.default_rng(seed)
    samples = np.linspace(sfreq, n_times - 1.5 * sfreq, n).astype(int)
    return [(int(s), codes[int(rng.integers(len(codes)))]) for s in samples]


def write_gdf(path: Path, data, sfreq: int, names, evts, *, n_records_field: int | None = None):
    """A GDF 1.25 file: int16 samples in records of one second, an event table of mode 1.

    ``n_records_field`` writes a lying record count into the header (the data stay).
    """
    n_ch, n = data.shape
    rec = int(sfreq)  # samples per record: one-second records
    n_records = n // rec
    data = data[:, : n_records * rec]
    phys = 500.0  # µV
    digital = np.clip(np.round(data * 1e6 / phys * 32767), -32767, 32767).astype("<i2")
    head = b"GDF 1.25"
    head += b"X X".ljust(80) + b"rec".ljust(80) + b"20240101120000" + b"00"
    head += struct.pack("<q", 256 * (n_ch + 1))
    head += b"\0" * 24 + b"\0" * 20
    head += struct.pack("<q", n_records if n_records_field is None else n_records_field)
    head += struct.pack("<II", 1, 1)  # record duration 1/1 s
    head += struct.pack("<I", n_ch)
    assert len(head) == 256
    var = b"".join(name.encode().ljust(16) for name in names)
    var += b" " * 80 * n_ch
    var += b"uV".ljust(8) * n_ch
    var += struct.pack(f"<{n_ch}d", *[-phys] * n_ch) + struct.pack(f"<{n_ch}d", *[phys] * n_ch)
    var += struct.pack(f"<{n_ch}q", *[-32767] * n_ch) + struct.pack(f"<{n_ch}q", *[32767] * n_ch)
    var += b" " * 80 * n_ch
    var += struct.pack(f"<{n_ch}i", *[rec] * n_ch)
    var += struct.pack(f"<{n_ch}i", *[3] * n_ch)  # int16
    var += b"\0" * 32 * n_ch
    body = b"".join(
        digital[:, r * rec : (r + 1) * rec].tobytes(order="C") for r in range(n_records)
    )
    table = bytes([1]) + int(sfreq).to_bytes(3, "little") + struct.pack("<I", len(evts))
    table += struct.pack(f"<{len(evts)}I", *[s + 1 for s, _ in evts])
    table += struct.pack(f"<{len(evts)}H", *[int(c) for _, c in evts])
    path.write_bytes(head + var + body + table)
    return path


def write_bdf(path: Path, data, sfreq: int, names, evts, *, n_records_field: int | None = None,
              samples_field: int | None = None):  # fmt: skip
    """A BioSemi BDF file: 24-bit samples in one-second records and a ``Status`` channel
    carrying the trigger codes on their samples (as ActiView writes them)."""
    n_ch, n = data.shape
    rec = int(sfreq)
    n_records = n // rec
    data = data[:, : n_records * rec]
    phys = 262143.0  # µV, BioSemi's range
    digital = np.round(data * 1e6 / phys * 8388607).astype(np.int64)
    status = np.zeros(n_records * rec, dtype=np.int64)
    for s, c in evts:
        status[s : s + 3] = int(c)  # a trigger held for a few samples
    signals_ = np.vstack([digital, status])
    labels = [*names, "Status"]
    ns = n_ch + 1

    def field(values, width):
        return b"".join(str(v).encode().ljust(width)[:width] for v in values)

    head = b"\xffBIOSEMI" + b"X X".ljust(80) + b"rec".ljust(80) + b"01.01.24" + b"12.00.00"
    head += str(256 * (ns + 1)).encode().ljust(8) + b"24BIT".ljust(44)
    head += str(n_records if n_records_field is None else n_records_field).encode().ljust(8)
    head += b"1".ljust(8) + str(ns).encode().ljust(4)
    assert len(head) == 256
    head += field(labels, 16) + field([""] * ns, 80) + field(["uV"] * n_ch + ["Boolean"], 8)
    head += field([-phys] * n_ch + [-8388608], 8) + field([phys] * n_ch + [8388607], 8)
    head += field([-8388608] * ns, 8) + field([8388607] * ns, 8) + field([""] * ns, 80)
    head += field([rec if samples_field is None else samples_field] * ns, 8)
    head += field([""] * ns, 32)
    body = bytearray()
    for r in range(n_records):
        for row in signals_:
            chunk = row[r * rec : (r + 1) * rec] & 0xFFFFFF
            body += b"".join(int(v).to_bytes(3, "little") for v in chunk)
    path.write_bytes(head + bytes(body))
    return path


def write_eeglab(path: Path, data, sfreq: float, names, evts, *, fdt: bool = True,
                 data_field: str | None = None):  # fmt: skip
    """An EEGLAB ``.set`` through MNE's export (eeglabio); with ``fdt`` its samples moved into
    a ``.fdt`` partner (float32, multiplexed, as EEGLAB writes it), the ``data`` field naming
    it (``data_field`` overrides the name written)."""
    import mne
    import scipy.io

    info = mne.create_info(list(names), float(sfreq), "eeg")
    raw = mne.io.RawArray(data, info, verbose="error")
    raw.set_annotations(
        mne.Annotations([s / sfreq for s, _ in evts], [0.0] * len(evts), [str(c) for _, c in evts])
    )
    mne.export.export_raw(path, raw, fmt="eeglab", overwrite=True, verbose="error")
    if fdt:
        mat = scipy.io.loadmat(path, appendmat=False)
        samples = np.asarray(mat["data"], dtype="<f4")  # µV, (n_channels, n_times)
        target = path.with_suffix(".fdt")
        samples.T.tofile(target)  # time-major: all channels of a sample together
        mat = {k: v for k, v in mat.items() if not k.startswith("__")}
        mat["data"] = data_field if data_field is not None else target.name
        scipy.io.savemat(path, mat, appendmat=False)
    return path


def oddball(sfreq: float = 256.0, n_events: int = 120, seed: int = 0, codes=(96, 1),
            n_channels: int = 6):  # fmt: skip
    """``(data in volts, channel names, events)``: background EEG (AR(1) + white noise) with one
    event a second on an exact sample; error events (``codes[0]``, 25 %) carry a P300-like
    response (10 µV at 0.3 s), correct ones (``codes[1]``) none."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    n = int((n_events + 3.0) * sfreq)
    data = lfilter([1.0], [1, -0.95], rng.standard_normal((n_channels, n)), axis=1) * 2e-6
    data += rng.standard_normal((n_channels, n)) * 2e-6
    samples = np.round((1.5 + np.arange(n_events) + rng.uniform(-0.1, 0.1, n_events)) * sfreq)
    is_error = rng.random(n_events) < 0.25
    t = np.arange(int(0.8 * sfreq)) / sfreq
    wave = 10e-6 * (np.exp(-(((t - 0.3) / 0.05) ** 2)) - 0.6 * np.exp(-(((t - 0.2) / 0.03) ** 2)))
    pattern = np.linspace(1.0, 0.2, n_channels)
    for i, err in zip(samples.astype(int), is_error, strict=True):
        if err:
            data[:, i : i + len(t)] += pattern[:, None] * wave[None]
    names = ["Fz", "Cz", "Pz", "Oz", "C3", "C4", "P3", "P4"][:n_channels]
    evts = [(int(i), codes[0] if e else codes[1]) for i, e in zip(samples, is_error, strict=True)]
    return data, names, evts


def write_gdf2(path: Path, data, sfreq: int, names, evts, *, n_records_field: int | None = None):
    """A GDF 2.20 file (as BioSig writes them): int16 records of one second, physical units
    as codes (4275 = µV), an event table of mode 1 with a 3-byte count and a float32 rate."""
    n_ch, n = data.shape
    rec = int(sfreq)
    n_records = n // rec
    data = data[:, : n_records * rec]
    phys = 500.0
    digital = np.clip(np.round(data * 1e6 / phys * 32767), -32767, 32767).astype("<i2")
    head = b"GDF 2.20" + b"X X".ljust(66) + b"\0" * 10 + b"\0" * 4 + b"rec".ljust(64)
    head += b"\0" * 16 + struct.pack("<QQ", 0, 0)  # location; start date, birthday unknown
    head += struct.pack("<H", n_ch + 1) + b"\0" * 6 + b"\0" * 8 + b"\0" * 6
    head += struct.pack("<3H", 0, 0, 0) + struct.pack("<6f", *[0.0] * 6)
    head += struct.pack("<q", n_records if n_records_field is None else n_records_field)
    head += struct.pack("<II", 1, 1) + struct.pack("<HH", n_ch, 0)
    assert len(head) == 256
    var = b"".join(name.encode().ljust(16) for name in names) + b" " * 80 * n_ch
    var += b"uV".ljust(6) * n_ch + struct.pack(f"<{n_ch}H", *[4275] * n_ch)
    var += struct.pack(f"<{n_ch}d", *[-phys] * n_ch) + struct.pack(f"<{n_ch}d", *[phys] * n_ch)
    var += struct.pack(f"<{n_ch}d", *[-32767.0] * n_ch)
    var += struct.pack(f"<{n_ch}d", *[32767.0] * n_ch)
    var += b"\0" * 68 * n_ch + struct.pack(f"<{3 * n_ch}f", *[0.0] * 3 * n_ch)
    var += struct.pack(f"<{n_ch}i", *[rec] * n_ch) + struct.pack(f"<{n_ch}i", *[3] * n_ch)
    var += b"\0" * 12 * n_ch + struct.pack(f"<{5 * n_ch}f", *[0.0] * 5 * n_ch)
    assert len(var) == 256 * n_ch
    body = b"".join(
        digital[:, r * rec : (r + 1) * rec].tobytes(order="C") for r in range(n_records)
    )
    table = bytes([1]) + len(evts).to_bytes(3, "little") + struct.pack("<f", float(sfreq))
    table += struct.pack(f"<{len(evts)}I", *[s + 1 for s, _ in evts])
    table += struct.pack(f"<{len(evts)}H", *[int(c) for _, c in evts])
    path.write_bytes(head + var + body + table)
    return path
