"""Uploads that survive a network failure: a local outbox, retried, never duplicated.

A session file is first *kept*: copied into the outbox folder under its SHA-256 with a small
JSON entry (server, subject, game, sampling rate, attempts, last error); only then is it
sent (:func:`rig.upload.upload_file`: streamed, retried with back-off). The outcome moves the
entry, atomically (``os.rename``), to one of three folders::

    <outbox>/pending/<sha256>/   entry.json + the file   waiting (network down, server 5xx)
    <outbox>/sent/<sha256>.json  the server's answer     stored (201) or already there (409)
    <outbox>/refused/<sha256>/   entry.json + the file   the server refused it (4xx): kept
                                                          for a person to look at, not retried

Pending entries are retried by every later :meth:`Outbox.flush`: each ``errp rig`` command
flushes the outbox when it starts (:func:`flush_at_start`), and ``errp rig outbox`` does it
by hand. Nothing is ever uploaded twice: adding a file whose SHA-256 is already in the outbox
returns the existing entry, and the platform answers 409 ("duplicate") for a file it already
holds (it de-duplicates by SHA-256), which counts as sent -- so a reply lost after the server
stored the file is harmless. The API token is never written to disk: it is given to each
flush. A flush holds an exclusive lock on ``<outbox>/.lock`` so that two rig processes never
send the same entry at once.

The folder is ``$ERRP_RIG_OUTBOX`` or ``~/.local/share/errp/outbox``.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import logging
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

from rig.upload import UploadError, upload_file

__all__ = ["Entry", "FlushReport", "Outbox", "default_outbox_dir", "flush_at_start", "sha256_file"]

logger = logging.getLogger(__name__)

ENTRY_FORMAT = "errp-rig-outbox/v1"
_REFUSED = re.compile(r": refused \((\d{3})\b")
"""How :func:`rig.upload.upload_file` reports a 4xx answer. 401/403 (token) and 408/429
(busy) say nothing about the file: such entries stay pending."""


def default_outbox_dir() -> Path:
    """``$ERRP_RIG_OUTBOX``, else ``~/.local/share/errp/outbox``."""
    env = os.environ.get("ERRP_RIG_OUTBOX")
    return Path(env) if env else Path.home() / ".local" / "share" / "errp" / "outbox"


def sha256_file(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (what the platform de-duplicates uploads by)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


@dataclass
class Entry:
    """One file waiting in (or gone through) the outbox.

    Attributes
    ----------
    sha256 : str
        The file's hex SHA-256 (its name in the outbox).
    name : str
        The file name (kept: the platform reads the format from the suffix).
    server, subject, game : str
        Where and as what it is uploaded.
    sfreq : float or None
        Sampling rate the server must find in it.
    source : str
        Where the file was when it was added.
    added : float
        Unix time it was added.
    attempts : int
        Flushes that tried to send it.
    last_error : str
        Why the last attempt failed.
    status : str
        ``pending``, ``sent`` or ``refused``.
    answer : dict
        The server's JSON answer (sent and refused entries).
    """

    sha256: str
    name: str
    server: str
    subject: str
    game: str
    sfreq: float | None = None
    source: str = ""
    added: float = 0.0
    attempts: int = 0
    last_error: str = ""
    status: str = "pending"
    answer: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"format": ENTRY_FORMAT, **asdict(self)}

    @classmethod
    def from_dict(cls, data: dict) -> Entry:
        if data.get("format") != ENTRY_FORMAT:
            raise ValueError(f"not an outbox entry (format={data.get('format')!r})")
        return cls(**{k: v for k, v in data.items() if k != "format"})


@dataclass
class FlushReport:
    """What one :meth:`Outbox.flush` did: entries sent (201), already on the server (409),
    refused (4xx) and still pending (network or server failure)."""

    stored: list[Entry] = field(default_factory=list)
    duplicates: list[Entry] = field(default_factory=list)
    refused: list[Entry] = field(default_factory=list)
    pending: list[Entry] = field(default_factory=list)
    skipped: bool = False
    """True when another process held the outbox lock (nothing was tried)."""

    @property
    def sent(self) -> list[Entry]:
        return self.stored + self.duplicates

    def summary(self) -> str:
        if self.skipped:
            return "outbox busy (another rig process is flushing it)"
        return (
            f"{len(self.stored)} uploaded, {len(self.duplicates)} already on the server, "
            f"{len(self.refused)} refused, {len(self.pending)} still waiting"
        )


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
    os.replace(tmp, path)


class Outbox:
    """A folder of session files waiting to be uploaded.

    Parameters
    ----------
    folder : path or None
        Default :func:`default_outbox_dir`.
    """

    def __init__(self, folder: str | os.PathLike | None = None) -> None:
        self.folder = Path(folder) if folder is not None else default_outbox_dir()
        for sub in ("pending", "sent", "refused"):
            (self.folder / sub).mkdir(parents=True, exist_ok=True)

    def __repr__(self) -> str:
        return f"Outbox({str(self.folder)!r})"

    # -- adding -----------------------------------------------------------------------
    def add(
        self,
        path: str | os.PathLike,
        *,
        server: str,
        subject: str,
        game: str,
        sfreq: float | None = None,
    ) -> Entry:
        """Keep a copy of ``path`` for upload; the same bytes are only ever kept once.

        Returns
        -------
        entry : Entry
            The new entry, or the existing one (pending, sent or refused) for these bytes.

        Raises
        ------
        FileNotFoundError
            ``path`` is not a file.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file")
        digest = sha256_file(path)
        existing = self.find(digest)
        if existing is not None:
            logger.info("%s is already in the outbox (%s)", path, existing.status)
            return existing
        entry = Entry(
            sha256=digest, name=path.name, server=server.rstrip("/"), subject=subject,
            game=game, sfreq=sfreq, source=str(path.resolve()), added=time.time(),
        )  # fmt: skip
        staging = Path(tempfile.mkdtemp(prefix=".adding-", dir=self.folder))
        try:
            shutil.copyfile(path, staging / path.name)
            if sha256_file(staging / path.name) != digest:
                raise OSError(f"{path} changed while it was copied into the outbox")
            _write_json(staging / "entry.json", entry.to_dict())
            os.rename(staging, self.folder / "pending" / digest)
        except OSError:
            shutil.rmtree(staging, ignore_errors=True)
            if self.find(digest) is not None:  # another process added it meanwhile
                return self.find(digest)  # type: ignore[return-value]
            raise
        logger.info("kept %s in the outbox as %s", path, digest[:12])
        return entry

    # -- reading ----------------------------------------------------------------------
    def find(self, sha256: str) -> Entry | None:
        """The entry of these bytes, wherever it is, or None."""
        for sub in ("pending", "refused"):
            entry_file = self.folder / sub / sha256 / "entry.json"
            if entry_file.is_file():
                return Entry.from_dict(json.loads(entry_file.read_text(encoding="utf-8")))
        sent = self.folder / "sent" / f"{sha256}.json"
        if sent.is_file():
            return Entry.from_dict(json.loads(sent.read_text(encoding="utf-8")))
        return None

    def _entries(self, sub: str) -> Iterator[Entry]:
        for entry_file in sorted((self.folder / sub).glob("*/entry.json")):
            try:
                yield Entry.from_dict(json.loads(entry_file.read_text(encoding="utf-8")))
            except (ValueError, TypeError, OSError) as exc:
                logger.error("%s: unreadable outbox entry (%s); left as it is", entry_file, exc)

    def pending(self) -> list[Entry]:
        """Entries waiting to be sent, oldest first."""
        return sorted(self._entries("pending"), key=lambda e: e.added)

    def refused(self) -> list[Entry]:
        """Entries the server refused (kept, not retried)."""
        return sorted(self._entries("refused"), key=lambda e: e.added)

    def sent(self) -> list[Entry]:
        """Entries the server holds."""
        out = []
        for f in sorted((self.folder / "sent").glob("*.json")):
            out.append(Entry.from_dict(json.loads(f.read_text(encoding="utf-8"))))
        return sorted(out, key=lambda e: e.added)

    # -- sending ----------------------------------------------------------------------
    @contextlib.contextmanager
    def _locked(self) -> Iterator[bool]:
        with open(self.folder / ".lock", "a+") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                yield False
                return
            try:
                yield True
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def flush(
        self,
        token: str,
        *,
        server: str | None = None,
        retries: int = 1,
        backoff: float = 1.0,
        timeout: float = 120.0,
    ) -> FlushReport:
        """Try to send every pending entry (of ``server``, when given).

        Parameters
        ----------
        token : str
            The rig's API token (used, never stored).
        server : str or None
            Only entries for this server URL.
        retries, backoff, timeout
            Per entry, as in :func:`rig.upload.upload_file`.

        Returns
        -------
        report : FlushReport
        """
        report = FlushReport()
        with self._locked() as got:
            if not got:
                report.skipped = True
                return report
            for entry in self.pending():
                if server is not None and entry.server != server.rstrip("/"):
                    continue
                self._send(entry, token, retries, backoff, timeout, report)
        if report.stored or report.duplicates or report.refused or report.pending:
            logger.info("outbox %s: %s", self.folder, report.summary())
        return report

    def _send(self, entry: Entry, token, retries, backoff, timeout, report: FlushReport) -> None:
        folder = self.folder / "pending" / entry.sha256
        entry.attempts += 1
        try:
            result = upload_file(
                folder / entry.name, server=entry.server, token=token, subject=entry.subject,
                game=entry.game, sfreq=entry.sfreq, retries=retries, backoff=backoff,
                timeout=timeout,
            )  # fmt: skip
        except UploadError as exc:
            entry.last_error = str(exc)
            refused = _REFUSED.search(entry.last_error)
            status = int(refused.group(1)) if refused else None
            if status is not None and status not in (401, 403, 408, 429):
                # the server refused this file (4xx): retrying cannot help
                entry.status = "refused"
                _write_json(folder / "entry.json", entry.to_dict())
                os.rename(folder, self.folder / "refused" / entry.sha256)
                logger.error("outbox: %s refused by %s: %s", entry.name, entry.server, exc)
                report.refused.append(entry)
            else:
                _write_json(folder / "entry.json", entry.to_dict())
                logger.warning("outbox: %s kept for a later try (%s)", entry.name, exc)
                report.pending.append(entry)
            return
        entry.status, entry.answer, entry.last_error = "sent", dict(result.body), ""
        entry.answer["status"] = result.status
        _write_json(self.folder / "sent" / f"{entry.sha256}.json", entry.to_dict())
        shutil.rmtree(folder, ignore_errors=True)
        (report.duplicates if result.duplicate else report.stored).append(entry)

    def send(
        self,
        path: str | os.PathLike,
        *,
        server: str,
        token: str,
        subject: str,
        game: str,
        sfreq: float | None = None,
        retries: int = 3,
        backoff: float = 1.0,
    ) -> Entry:
        """Keep ``path`` in the outbox, then try to upload it (and whatever else waits).

        Returns
        -------
        entry : Entry
            Its state after the try: ``sent``, ``refused`` or ``pending`` (kept for the next
            flush). Never raises for a network failure.
        """
        entry = self.add(path, server=server, subject=subject, game=game, sfreq=sfreq)
        if entry.status == "pending":
            self.flush(token, server=server, retries=retries, backoff=backoff)
        return self.find(entry.sha256) or entry


def flush_at_start(
    token: str | None,
    *,
    server: str | None = None,
    folder=None,
    retries: int = 0,
    timeout: float = 5.0,
) -> FlushReport | None:
    """What every ``errp rig`` command does first: retry the uploads a past session left.

    Only the entries for ``server`` (this run's ``--upload``) are sent: the token goes to no
    other server, whatever an older entry recorded. Quiet when the outbox is empty; never
    raises for a network failure, and a short ``timeout`` keeps an unreachable server from
    holding up the session. Without a token or a server the waiting entries are only
    counted and logged.
    """
    outbox = Outbox(folder)
    waiting = outbox.pending()
    if not waiting:
        return None
    if not token or not server:
        logger.warning(
            "%d session file(s) wait in the outbox %s: send them with 'errp rig outbox "
            "--flush --server URL --token TOKEN' (or pass --upload and --token)",
            len(waiting),
            outbox.folder,
        )
        return None
    mine = [e for e in waiting if e.server == server.rstrip("/")]
    if not mine:
        return None
    logger.info("retrying %d upload(s) left in the outbox %s", len(mine), outbox.folder)
    return outbox.flush(token, server=server, retries=retries, timeout=timeout)


# --------------------------------------------------------------------------- CLI
def add_outbox_parser(rig_subparsers) -> None:
    """``errp rig outbox``: list the waiting uploads, ``--flush`` to send them now."""
    parser = rig_subparsers.add_parser(
        "outbox",
        help="list (and --flush) the session uploads waiting in the rig's outbox",
        description=(
            "Session files are kept in the outbox before they are uploaded, so a network "
            "failure loses nothing: every 'errp rig' command retries them when it starts. "
            "This lists what waits, what the server refused (kept, not retried) and what was "
            "sent; --flush sends the waiting ones now. A file is never uploaded twice (the "
            "server recognises it by SHA-256)."
        ),
    )
    parser.add_argument("--outbox", metavar="DIR", help="the folder (default $ERRP_RIG_OUTBOX)")
    parser.add_argument("--flush", action="store_true", help="upload the waiting files now")
    parser.add_argument(
        "--token",
        default=os.environ.get("ERRP_RIG_TOKEN"),
        help="the rig's API token, for --flush (env ERRP_RIG_TOKEN)",
    )
    parser.add_argument(
        "--server",
        default=os.environ.get("ERRP_SERVER"),
        help="for --flush: send the entries recorded for this server URL, the only one that "
        "gets the token (env ERRP_SERVER)",
    )
    parser.add_argument("--json", action="store_true", help="print the entries as JSON")
    parser.set_defaults(func=outbox_command)


def outbox_command(args) -> int:
    outbox = Outbox(args.outbox)
    status = 0
    if args.flush:
        if not args.token or not args.server:
            logger.error(
                "--flush needs --server URL and --token (or ERRP_SERVER, ERRP_RIG_TOKEN): the "
                "token is sent to that server only"
            )
            return 2
        report = outbox.flush(args.token, server=args.server)
        print(f"{outbox.folder}: {report.summary()}")
        status = 1 if report.pending or report.refused else 0
    groups = {"pending": outbox.pending(), "refused": outbox.refused(), "sent": outbox.sent()}
    if args.json:
        print(json.dumps({k: [e.to_dict() for e in v] for k, v in groups.items()}, indent=1))
        return status
    for name, entries in groups.items():
        print(f"{name}: {len(entries)}")
        for e in entries if name != "sent" else entries[-5:]:
            when = time.strftime("%Y-%m-%d %H:%M", time.localtime(e.added))
            why = f"  ({e.last_error})" if e.last_error else ""
            print(f"  {when}  {e.name}  {e.subject}/{e.game} -> {e.server}{why}")
    return status
