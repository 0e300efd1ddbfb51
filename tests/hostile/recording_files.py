"""Hostile recording files, built here byte by byte for tests/hostile/test_hostile_recording_files.py
and benchmarks/bench_upload_memory.py: BrainVision headers naming server files in every
syntax MNE's ConfigParser accepts, FIF files whose "next part" is a server file, bombs
(zips, headers, CSV lines) and the HTTP upload through the real rig API."""

from __future__ import annotations

import functools
import http.client
import io
import json
import uuid
import zipfile
from pathlib import Path
from urllib.parse import urlsplit


def simulated_raw(actions: int = 24, seed: int = 3):
    """A short simulated Maze session (16 EEG channels, SAP markers); a fresh copy."""
    return _simulated(actions, seed).copy()


@functools.lru_cache(maxsize=4)
def _simulated(actions: int, seed: int):
    from eeg.simulate import cohort, simulate_session

    return simulate_session(cohort(5)[0], "maze", actions, seed=seed, pause=2.0)


def brainvision_members(raw, folder: Path, stem: str = "session") -> dict[str, bytes]:
    """``{name: bytes}`` of the ``.vhdr``, ``.vmrk`` and ``.eeg`` MNE's exporter writes."""
    from eeg.io import write_brainvision

    folder.mkdir(parents=True, exist_ok=True)
    header = write_brainvision(folder / f"{stem}.vhdr", raw, overwrite=True)
    return {
        p.name: p.read_bytes()
        for p in (header, header.with_suffix(".vmrk"), header.with_suffix(".eeg"))
    }


def zip_of(path: Path, members: dict[str, bytes], *, compress: bool = True) -> Path:
    """A zip of ``members`` (deflated unless ``compress`` is false)."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "w", compression=method) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def understate_sizes(archive: bytes, declared: int) -> bytes:
    """The zip with every member's uncompressed size, in its local header and in the central
    directory, replaced by ``declared`` (a zip bomb that lies about what it holds)."""
    import struct

    data = bytearray(archive)
    for signature, offset in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        start = 0
        while (at := data.find(signature, start)) != -1:
            data[at + offset : at + offset + 4] = struct.pack("<I", declared)
            start = at + 4
    return bytes(data)


def replace_line(header: bytes, key: str, *lines: str) -> bytes:
    """The header with its ``key=...`` line replaced by ``lines`` (Latin-1 text)."""
    out = []
    for line in header.decode("latin-1").splitlines():
        if line.split("=", 1)[0].strip().lower() == key.lower():
            out.extend(lines)
        else:
            out.append(line)
    return ("\r\n".join(out) + "\r\n").encode("latin-1")


def brainvision_reference_variants(target: str) -> dict[str, callable]:
    """Header edits that make MNE open ``target`` as the data or marker file, in every
    syntax its ConfigParser set-up accepts (and decoys the old line-by-line check missed).
    ``{variant: edit(header bytes) -> header bytes}``."""

    def data(*lines):
        return lambda header: replace_line(header, "DataFile", *lines)

    def decoy(header: bytes) -> bytes:  # the real line before [Comment], a decoy after it
        edited = replace_line(header, "DataFile", f"DataFile: {target}")
        if b"[Comment]" not in edited:
            edited += b"\r\n[Comment]\r\n"
        return edited + b"DataFile=session.eeg\r\n"

    return {
        "colon": data(f"DataFile: {target}"),
        "lower case, spaces": data(f"datafile   =   {target}"),
        "upper case key": data(f"DATAFILE={target}"),
        "decoy after [Comment]": decoy,
        "continuation line": data("DataFile=", f"  {target}"),
        "tab and colon": data(f"DataFile\t:\t{target}"),
        "marker file, colon": lambda h: replace_line(h, "MarkerFile", f"MarkerFile: {target}"),
        "marker file, lower case": lambda h: replace_line(h, "MarkerFile", f"markerfile={target}"),
        "ascii with SkipLines": lambda h: replace_line(
            replace_line(h, "DataFile", f"DataFile={target}"), "DataFormat", "DataFormat=ASCII"
        ).replace(
            b"[Binary Infos]",
            b"[ASCII Infos]\r\nDecimalSymbol=.\r\nSkipLines=2\r\n"
            b"SkipColumns=0\r\n\r\n[Binary Infos]",
        ),  # fmt: skip
    }


def fif_with_next_part(path: Path, next_name: str | None, *, gzip: bool = False) -> Path:
    """A split-FIF first part whose reference block names ``next_name`` as its next part
    (None: only the part number, from which MNE makes ``<name>-1.fif``). Written by MNE's
    own writer with the name it writes swapped."""
    import gzip as gz

    import mne
    import mne.io.base as base
    import numpy as np
    from mne._fiff.constants import FIFF

    raw = simulated_raw()
    big = mne.io.RawArray(np.tile(raw.get_data(), (1, 8)) * 0, raw.info, verbose="error")
    big.set_annotations(raw.annotations)
    folder = path.parent / f"split-{uuid.uuid4().hex[:8]}"
    folder.mkdir()
    real = base.write_string

    def swapped(fid, kind, data):
        if kind == FIFF.FIFF_REF_FILE_NAME:
            if next_name is None:
                return None  # MNE then builds the name from FIFF_REF_FILE_NUM
            data = next_name
        return real(fid, kind, data)

    base.write_string = swapped
    try:
        big.save(folder / "part_raw.fif", split_size="1.5MB", buffer_size_sec=1, verbose="error")
    finally:
        base.write_string = real
    first = (folder / "part_raw.fif").read_bytes()
    path.write_bytes(gz.compress(first) if gzip else first)
    return path


def http_upload(base_url: str, token: str, name: str, data: bytes, **fields) -> tuple[int, dict]:
    """``POST /api/recordings/`` over a real connection (multipart, ``Authorization: Token``);
    ``(status, JSON answer)``."""
    boundary = uuid.uuid4().hex
    body = io.BytesIO()
    for key, value in {"subject": "S01", "game": "auto", **fields}.items():
        body.write(f'--{boundary}\r\nContent-Disposition: form-data; name="{key}"\r\n\r\n'
                   f"{value}\r\n".encode())  # fmt: skip
    body.write(f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="{name}"'
               "\r\nContent-Type: application/octet-stream\r\n\r\n".encode())  # fmt: skip
    body.write(data)
    body.write(f"\r\n--{boundary}--\r\n".encode())
    where = urlsplit(base_url)
    connection = http.client.HTTPConnection(where.hostname, where.port, timeout=120)
    try:
        connection.request("POST", "/api/recordings/", body=body.getvalue(), headers={
            "Authorization": f"Token {token}",
            "Content-Type": f"multipart/form-data; boundary={boundary}",
        })  # fmt: skip
        response = connection.getresponse()
        text = response.read()
    finally:
        connection.close()
    try:
        return response.status, json.loads(text)
    except ValueError:
        return response.status, {"raw": text.decode("utf-8", "replace")}
