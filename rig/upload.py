"""Upload session files to an ErrP Lab server's rig API (``POST /api/recordings/``).

The body is streamed from disk as multipart/form-data with a known length (a 15-minute
session never sits in memory), network failures and 5xx answers are retried with
exponential back-off, and a 409 "duplicate" answer counts as success: the server already
holds that exact file, so retrying an upload after a lost reply never duplicates it.
"""

from __future__ import annotations

import http.client
import json
import logging
import mimetypes
import os
import secrets
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from rig.platform_http import open_connection

logger = logging.getLogger(__name__)

CHUNK = 256 * 1024


class UploadError(RuntimeError):
    """The server refused the file (4xx) or could not be reached after every retry."""


@dataclass(frozen=True)
class UploadResult:
    path: Path
    status: int
    body: dict

    @property
    def recording_id(self) -> int | None:
        return self.body.get("id") or self.body.get("recording")

    @property
    def duplicate(self) -> bool:
        return self.status == 409


def _multipart(
    path: Path, fields: dict[str, str], boundary: str, markers: Path | None = None
) -> tuple[list, int]:
    """Parts of the body (bytes or the file path) and the total length in bytes."""
    parts: list[bytes | Path] = []
    for name, value in fields.items():
        parts.append(
            f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"\r\n\r\n{value}\r\n'.encode()
        )
    for field_name, file_path in (("file", path), ("markers", markers)):
        if file_path is None:
            continue
        content_type = mimetypes.guess_type(file_path.name)[0] or "application/octet-stream"
        safe_name = file_path.name.replace('"', "_")
        parts.append(
            (
                f'--{boundary}\r\nContent-Disposition: form-data; name="{field_name}"; '
                f'filename="{safe_name}"\r\nContent-Type: {content_type}\r\n\r\n'
            ).encode()
        )
        parts.append(file_path)
        parts.append(b"\r\n")
    parts[-1] = f"\r\n--{boundary}--\r\n".encode()
    length = sum(len(p) if isinstance(p, bytes) else p.stat().st_size for p in parts)
    return parts, length


def _body_chunks(parts: list, on_bytes: Callable[[int], None]) -> Iterator[bytes]:
    for part in parts:
        if isinstance(part, bytes):
            on_bytes(len(part))
            yield part
            continue
        with open(part, "rb") as handle:
            while chunk := handle.read(CHUNK):
                on_bytes(len(chunk))
                yield chunk


def subject_from_name(name: str) -> str:
    """The subject code a file name carries, or ``""``: BIDS ``sub-<label>``, else a token
    like ``S01`` / ``P07`` between ``_ - . `` separators (the upload page's rule)."""
    import re

    base = re.sub(r"\.[^.]*$", "", Path(name).name)
    bids = re.search(r"(?:^|[_-])sub-([A-Za-z0-9]{1,32})(?=[_.-]|$)", base)
    if bids:
        return bids.group(1)
    for token in re.split(r"[_.\s-]+", base):
        if re.fullmatch(r"[SsPp]\d{1,4}", token):
            return token[0].upper() + token[1:]
    return ""


def marker_sidecar(path: Path) -> Path | None:
    """The marker code table beside a recording whose format takes one
    (:func:`eeg.io.suffixes.marker_sidecar`: ``<name>.markers.json`` beside a CSV or XDF)."""
    from eeg.io.suffixes import marker_sidecar as beside

    return beside(path)


def partner_files(main: Path) -> list[Path]:
    """The files that travel with the recording ``main`` in one zip (the table of
    :mod:`eeg.io.suffixes`): the partners its header names (BrainVision's data and marker
    files, EEGLAB's ``.fdt``), as its reader reads the names, and a BIDS recording's
    ``_events.tsv`` / ``_channels.tsv``. Empty: the file goes alone.

    Raises
    ------
    UploadError
        A partner is named outside the recording's folder, or a required one is missing.
    """
    from eeg.io import RecordingError
    from eeg.io.references import REFERENCE_OUTSIDE, plain_name, referenced_files
    from eeg.io.suffixes import bids_sidecars, file_format

    fmt = file_format(main.name)
    if fmt is None:
        return []
    try:
        named = dict(referenced_files(main)) if fmt.partners else {}
    except RecordingError as error:
        raise UploadError(f"{main}: {error.problem}") from None
    partners = []
    for partner in fmt.partners:
        name = named.get(partner.field) or main.stem + partner.suffix
        if not plain_name(name, main):
            raise UploadError(f"{main}: " + REFERENCE_OUTSIDE.format(field=partner.field))
        path = main.with_name(name)
        if path.is_file():
            partners.append(path)
        elif partner.required or partner.field in named:
            raise UploadError(f"{main}: its {partner.field} {name} is not beside it")
    return partners + list(bids_sidecars(main).values())


def recording_zip(main: Path, into: Path, partners: list[Path] | None = None) -> Path:
    """A zip of ``main`` and its :func:`partner_files` (what the server takes as one
    recording), written into folder ``into``."""
    import zipfile

    partners = partner_files(main) if partners is None else partners
    archive = into / (main.stem + ".zip")
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for member in (main, *partners):
            zf.write(member, member.name)
    return archive


def upload_file(
    path: str | os.PathLike,
    *,
    server: str,
    token: str,
    subject: str,
    game: str = "auto",
    sfreq: float | None = None,
    markers: str | os.PathLike | None = None,
    error_events: str | None = None,
    correct_events: str | None = None,
    task: str | None = None,
    simulated: bool | None = None,
    retries: int = 5,
    backoff: float = 1.0,
    timeout: float = 120.0,
    progress: Callable[[int, int], None] | None = None,
) -> UploadResult:
    """Upload one file; return the server's answer (201 stored, 409 already stored).

    Parameters
    ----------
    path : path-like
        The session file: any recording of :mod:`eeg.io.suffixes` (one with partners, a
        BrainVision ``.vhdr`` or an EEGLAB ``.set`` with its ``.fdt``, is zipped with them
        here), or such a ``.zip``.
    game : str
        ``wobble``, ``catch``, ``maze``, or ``auto``: the game the markers say.
    markers : path-like or None
        Marker code table of a CSV recording; default ``<name>.markers.json`` beside it.
    error_events, correct_events : str or None
        For a file whose events are not ErrP Lab markers: which of its events are errors
        and which correct (comma-separated codes as the file has them, ``*`` patterns);
        stored with the recording. Without them the server refuses such a file, listing its
        events with their counts.
    task : str or None
        The task of such a recording (e.g. ``oddball``; default the name's ``task-<label>``).
    simulated : bool or None
        Tell the server the session is simulated (a FIF of ErrP Lab's simulator says so
        itself).
    server : str
        Base URL, e.g. ``http://127.0.0.1:8000``.
    token : str
        The rig's API token (``manage.py rig_token NAME``).
    retries, backoff : int, float
        Network errors and 5xx answers are retried ``retries`` times, waiting
        ``backoff * 2**attempt`` seconds (capped at 60 s).
    progress : callable or None
        ``progress(sent_bytes, total_bytes)``.

    Raises
    ------
    UploadError
        On a 4xx answer other than 409 (with the server's message), or when every retry
        failed.
    """
    path = Path(path)
    if path.is_dir():  # errp upload gives a BIDS dataset's recordings one by one
        from eeg.io import RecordingError
        from eeg.io.bids_dataset import bids_recordings

        try:
            bids_recordings(path)
        except RecordingError as error:
            raise UploadError(str(error)) from None
        raise UploadError(f"{path}: a BIDS dataset folder: upload its recordings")
    if not path.is_file():
        raise UploadError(f"{path}: no such file")
    partners = partner_files(path)
    if partners:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="errp-upload-") as folder:
            archive = recording_zip(path, Path(folder), partners)
            result = upload_file(
                archive, server=server, token=token, subject=subject, game=game, sfreq=sfreq,
                error_events=error_events, correct_events=correct_events, task=task,
                simulated=simulated, retries=retries, backoff=backoff, timeout=timeout,
                progress=progress,
            )  # fmt: skip
            return UploadResult(path, result.status, result.body)
    markers = Path(markers) if markers is not None else marker_sidecar(path)
    if markers is not None and not markers.is_file():
        raise UploadError(f"{markers}: no such marker table")
    url = urlsplit(server.rstrip("/"))
    if url.scheme not in ("http", "https") or not url.hostname:
        raise UploadError(f"--server must be an http(s) URL, got {server!r}")
    fields = {"subject": subject, "game": game}
    if sfreq is not None:
        fields["sfreq"] = f"{sfreq:g}"
    for name, value in (
        ("error_events", error_events), ("correct_events", correct_events), ("task", task),
    ):  # fmt: skip
        if value is not None:
            fields[name] = value
    if simulated is not None:
        fields["simulated"] = "true" if simulated else "false"
    last_error = ""
    for attempt in range(retries + 1):
        boundary = secrets.token_hex(16)
        parts, length = _multipart(path, fields, boundary, markers)
        sent = 0

        def on_bytes(n: int, length: int = length) -> None:
            nonlocal sent
            sent += n
            if progress:
                progress(sent, length)

        connection = open_connection(url, timeout=timeout)
        try:
            connection.putrequest("POST", f"{url.path}/api/recordings/")
            connection.putheader("Authorization", f"Token {token}")
            connection.putheader("Content-Type", f"multipart/form-data; boundary={boundary}")
            connection.putheader("Content-Length", str(length))
            connection.endheaders()
            for chunk in _body_chunks(parts, on_bytes):
                connection.send(chunk)
            response = connection.getresponse()
            status, raw = response.status, response.read()
        except (OSError, http.client.HTTPException) as error:
            last_error = f"{type(error).__name__}: {error}"
            status, raw = None, b""
        finally:
            connection.close()
        if status is not None:
            try:
                body = json.loads(raw or b"{}")
            except ValueError:
                body = {"message": raw[:200].decode(errors="replace")}
            if status in (200, 201, 409):
                return UploadResult(path, status, body)
            if 400 <= status < 500:
                raise UploadError(
                    f"{path}: refused ({status} {body.get('error', '')}): {body.get('message', '')}"
                )
            last_error = f"server answered {status}"
        if attempt < retries:
            wait = min(backoff * 2**attempt, 60.0)
            logger.warning(
                "%s: %s; retrying in %.0f s (%d/%d)", path, last_error, wait, attempt + 1, retries
            )
            time.sleep(wait)
    raise UploadError(f"{path}: not uploaded after {retries + 1} tries ({last_error})")
