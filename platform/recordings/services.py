"""Writes of the recordings app: rig tokens and session uploads.

An upload is either stored completely (original bytes unmodified, a normalised FIF copy, one
database row) or not at all: files are assembled in a private staging folder named by the
server, moved into place inside the database transaction, and removed on any failure.
"""

from __future__ import annotations

import logging
import os
import secrets
import shutil
import uuid
import zipfile
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from django.conf import settings
from django.db import IntegrityError, transaction
from django.utils import timezone

from eeg.io.suffixes import READ_SUFFIXES, recording_suffix
from recordings.models import GAMES, Recording, Rig, Subject, hash_token

logger = logging.getLogger(__name__)


# Client file name suffix -> format name. The suffix is the only thing taken from the name.
def upload_suffixes() -> dict[str, str]:
    """The endings an upload may have -> format: every single-file recording ErrP Lab reads
    (:data:`eeg.io.suffixes.READ_SUFFIXES`), and BrainVision as a ``.zip`` of its three files
    (a ``.vhdr`` alone lacks its data)."""
    single = {s: f for s, f in READ_SUFFIXES.items() if f != "brainvision"}
    return {**single, ".zip": "brainvision"}


MAX_ZIP_MEMBERS = 8
MAX_ZIP_RATIO = 50  # uncompressed / compressed: refuse zip bombs


@dataclass
class UploadRejected(Exception):
    """An upload refused with a reason; ``code`` is stable for clients, ``message`` for people."""

    code: str
    message: str
    status: int = 400
    field: str = "file"
    existing: Recording | None = None
    """The stored recording a duplicate matches (for the server's own use)."""
    existing_visible: bool = False
    """Whether the caller may see ``existing`` (its own rig's, or staff): only then does the
    answer name it; another rig's recording is as absent as a missing one."""

    def __str__(self) -> str:
        return self.message

    def as_json(self) -> dict:
        body = {"error": self.code, "field": self.field, "message": self.message}
        if self.existing is not None and self.existing_visible:
            body["recording"] = self.existing.pk
        return body


def _duplicate(existing: Recording | None, rig: Rig | None, user, when: str) -> UploadRejected:
    """The 409 for a file stored before; names the recording only to a caller who may see it."""
    visible = existing is not None and (
        bool(getattr(user, "is_staff", False)) or (rig is not None and existing.rig_id == rig.pk)
    )
    where = f"recording {existing.pk}" if visible else "by another rig"
    return UploadRejected(
        "duplicate",
        f"this file was uploaded {when} ({where})",
        status=409,
        existing=existing,
        existing_visible=visible,
    )


def rig_create_token(*, name: str) -> tuple[Rig, str]:
    """Create the rig (or give it a new token) and return the token, shown only this once.

    The token never starts with ``-``: it is typed after ``errp upload --token``, where a
    leading dash reads as an option (one token in 64 of ``token_urlsafe`` did).
    """
    token = secrets.token_urlsafe(32)
    while token.startswith("-"):
        token = secrets.token_urlsafe(32)
    rig, _ = Rig.objects.update_or_create(
        name=name,
        defaults={"token_hash": hash_token(token), "token_prefix": token[:6], "active": True},
    )
    return rig, token


def rig_authenticate(*, token: str) -> Rig | None:
    rig = Rig.objects.filter(token_hash=hash_token(token), active=True).first()
    if rig is not None:
        Rig.objects.filter(pk=rig.pk).update(last_used_at=timezone.now())
    return rig


def _clean_display_name(name: str) -> str:
    base = os.path.basename(name.replace("\\", "/"))
    return "".join(ch for ch in base if ch.isprintable())[:200] or "upload"


def _extract_brainvision(archive: Path, into: Path) -> Path:
    """Unpack a BrainVision triplet from a zip safely; return the .vhdr path."""
    try:
        with zipfile.ZipFile(archive) as zf:
            members = [m for m in zf.infolist() if not m.is_dir()]
            if len(members) > MAX_ZIP_MEMBERS:
                raise UploadRejected(
                    "bad_archive",
                    f"the zip holds {len(members)} files; expected the 3 of a BrainVision recording",
                )
            total = sum(m.file_size for m in members)
            if total > MAX_ZIP_RATIO * max(archive.stat().st_size, 1):
                raise UploadRejected(
                    "bad_archive", "the zip expands implausibly (more than 50x): refused"
                )
            limit = settings.RECORDINGS_MAX_UPLOAD_BYTES
            if total > limit:
                raise UploadRejected(
                    "too_large",
                    f"the zip expands to more than the {limit / 1024**2:.0f} MiB upload limit",
                    status=413,
                )
            budget = limit  # what the members really expand to, whatever their headers say
            for member in members:
                # Flatten: names from the archive never choose where files go.
                name = _clean_display_name(member.filename)
                if name in (".", "..") or name.startswith("."):
                    raise UploadRejected(
                        "bad_archive", f"the zip holds a member named {name!r}: refused"
                    )
                target = into / name
                with zf.open(member) as source, open(target, "wb") as out:
                    while chunk := source.read(1024 * 1024):
                        budget -= len(chunk)
                        if budget < 0:
                            raise UploadRejected(
                                "too_large",
                                f"the zip expands to more than the {limit / 1024**2:.0f} MiB "
                                "upload limit",
                                status=413,
                            )
                        out.write(chunk)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError):
        raise UploadRejected("not_eeg", "the .zip file is not a valid zip archive") from None
    except (OSError, RuntimeError) as error:  # e.g. an encrypted member, a CRC error
        logger.info("zip upload refused: %s", error)
        raise UploadRejected("bad_archive", "the zip could not be unpacked") from None
    headers = sorted(into.glob("*.vhdr"))
    if len(headers) != 1:
        raise UploadRejected(
            "bad_archive", f"the zip must hold exactly one .vhdr header, found {len(headers)}"
        )
    _check_brainvision_references(headers[0])
    return headers[0]


_REFERENCE_KEYS = ("datafile", "markerfile")


def _check_brainvision_references(header: Path) -> None:
    """The files a BrainVision header (and its marker file) names must be files of the
    archive, by base name: a header naming ``/etc/passwd``, ``../x`` or ``/dev/zero`` is
    refused by name, never opened."""
    folder = header.parent
    present = {p.name for p in folder.iterdir() if p.is_file()}
    texts = [header]
    for path in texts:
        for line in path.read_text(encoding="latin-1", errors="replace").splitlines():
            key, sep, value = line.partition("=")
            if not sep or key.strip().lower() not in _REFERENCE_KEYS:
                continue
            value = value.strip()
            plain = value and "/" not in value and "\\" not in value and value not in (".", "..")
            if not plain or ":" in value or value not in present:
                raise UploadRejected(
                    "bad_archive",
                    f"{header.name} names {key.strip()}={_clean_display_name(value)!r}, which "
                    "is not a file of the archive (only files inside the zip are read)",
                )
            if key.strip().lower() == "markerfile" and (folder / value) not in texts:
                texts.append(folder / value)


def _read(
    path: Path,
    file_format: str,
    marker_table: Path | None,
    *,
    board: str | None,
    display_name: str,
    staging: Path,
):
    """Read and validate with the EEG package's readers; map their errors to rejections.

    Messages name the client's file, never the server's staging path.
    """

    def public(text: str) -> str:
        for private in (str(path), repr(path), str(staging)):
            text = text.replace(private, display_name)
        return text

    import mne

    from recordings.sandbox import read_timeout_s, read_to_fif

    kwargs = {"markers": marker_table} if marker_table is not None else {}
    if board and path.suffix == ".csv" and not _starts_with(path, b"Time:"):
        kwargs["board"] = board  # BrainFlow CSVs (not OpenViBE's) do not say which board wrote them
    # Read in a child with a memory and a time limit (recordings.sandbox): a hostile file
    # costs that child, not this web process.
    out = staging / "normalised_raw.fif"
    outcome = read_to_fif(path, kwargs, out)
    if outcome.kind == "recording_error":  # our readers' own messages, written for the client
        raise UploadRejected("invalid_recording", public(outcome.message))
    if outcome.kind == "memory":
        raise UploadRejected(
            "too_large", f"{display_name}: reading it needs more memory than allowed", status=413
        )
    if outcome.kind == "timeout":
        raise UploadRejected(
            "too_large",
            f"{display_name}: reading it takes longer than {read_timeout_s():g} s",
            status=413,
        )
    if outcome.kind != "ok":
        # A third-party reader choking on hostile bytes; its text may hold server paths or
        # file contents: logged here, never sent back.
        logger.info("upload %s: the %s reader failed: %s", display_name, file_format, outcome)
        raise UploadRejected(
            "not_eeg",
            f"not a readable {file_format.upper()} recording: the file could not be parsed",
        )
    return mne.io.read_raw_fif(out, preload=True, verbose="error")


def _starts_with(path: Path, prefix: bytes) -> bool:
    with open(path, "rb") as handle:
        return handle.read(len(prefix)) == prefix


def _known_channel_names() -> set[str]:
    import mne

    return {name.lower() for name in mne.channels.make_standard_montage("colin27_1005").ch_names}


GAME_FROM_MARKERS = "auto"
"""The ``game`` of an upload that lets the markers say which game was played."""


def _check_content(raw, *, game: str, expected_sfreq: float | None):
    import mne

    from eeg.io import saps_from_raw

    sfreq = float(raw.info["sfreq"])
    if expected_sfreq is not None and abs(sfreq - expected_sfreq) > 1e-6:
        raise UploadRejected(
            "sfreq_mismatch",
            f"the file is sampled at {sfreq:g} Hz, the upload said {expected_sfreq:g} Hz",
            field="sfreq",
        )
    eeg_names = [raw.ch_names[i] for i in mne.pick_types(raw.info, eeg=True, exclude=[])]
    known = _known_channel_names()
    unknown = [name for name in eeg_names if name.lower() not in known]
    if unknown:
        raise UploadRejected(
            "unknown_channels", f"channel names not in the 10-05 system: {', '.join(unknown[:10])}"
        )
    saps = saps_from_raw(raw)
    if not saps:
        raise UploadRejected(
            "no_markers", "the recording carries no SAP markers (sap/v1 annotations)"
        )
    games = sorted({sap.game for sap in saps})
    if game == GAME_FROM_MARKERS:
        if len(games) != 1:
            raise UploadRejected(
                "several_games",
                f"the markers are from {', '.join(games)}: a recording holds one game",
                field="game",
            )
        return saps
    if games != [game]:
        raise UploadRejected(
            "game_mismatch",
            f"the markers are from {', '.join(games)}, the upload said {game}",
            field="game",
        )
    return saps


def _known_date(meas_date, file_format: str) -> datetime | None:
    """The recording date, None where the file carries none: no date, the epoch, or EDF's
    01.01.85 (what EDF writers put when they know no date; EDF cannot say "unknown")."""
    if not isinstance(meas_date, datetime) or meas_date.year <= 1971:
        return None
    edf_unknown = (meas_date.year, meas_date.month, meas_date.day) == (1985, 1, 1)
    if file_format in ("edf", "bdf") and edf_unknown and not (meas_date.hour or meas_date.minute):
        return None
    return meas_date


def recording_upload(
    *,
    upload,
    subject_code: str,
    game: str,
    rig: Rig | None = None,
    user=None,
    expected_sfreq: float | None = None,
    marker_table=None,
    board: str | None = None,
) -> Recording:
    """Validate and store one uploaded session file.

    Parameters
    ----------
    upload : django.core.files.uploadedfile.TemporaryUploadedFile
        Streamed to disk by :class:`recordings.uploads.HashingTemporaryFileUploadHandler`
        (``upload.sha256`` set).
    subject_code, game : str
        Metadata of the session; the game must match the markers, or be ``"auto"``
        (:data:`GAME_FROM_MARKERS`): the markers' game.
    rig, user : the sender (a rig token or a staff account).
    expected_sfreq : float or None
        When given, the file's sampling rate must equal it.
    marker_table : uploaded file or None
        Side-car code table (.json / .tsv) for numeric-only marker channels (BrainFlow and
        OpenViBE CSV).
    board : str or None
        BrainFlow board of a BrainFlow CSV (e.g. ``CYTON_BOARD``); default Cyton+Daisy.

    Raises
    ------
    UploadRejected
        With a code and a message naming the problem; nothing is stored.
    """
    from recordings.analysis import channel_quality, error_minus_correct, marker_timeline
    from recordings.models import subject_code_validator

    if game not in dict(GAMES) and game != GAME_FROM_MARKERS:
        raise UploadRejected(
            "bad_field",
            f"game must be one of {', '.join(dict(GAMES))} or '{GAME_FROM_MARKERS}' (from the "
            "markers)",
            field="game",
        )
    try:
        subject_code_validator(subject_code)
    except Exception:  # noqa: BLE001 - ValidationError; re-raised as a rejection
        raise UploadRejected(
            "bad_field",
            "subject must be a pseudonymous code of 1-32 letters, digits, '_' or '-'",
            field="subject",
        ) from None
    display_name = _clean_display_name(upload.name or "")
    suffix = recording_suffix(display_name)
    file_format = upload_suffixes().get(suffix)
    if file_format is None:
        raise UploadRejected(
            "unsupported_format",
            f"files ending in '{suffix or display_name}' are not EEG recordings ErrP Lab reads (FIF, EDF, BDF, BrainVision .zip, BrainFlow/OpenViBE .csv, XDF)",
        )
    sha256 = getattr(upload, "sha256", None) or _sha256_of(upload)
    existing = Recording.objects.filter(sha256=sha256).first()
    if existing is not None:
        raise _duplicate(existing, rig, user, "before")

    from core import media

    # Assembled in a local folder, stored through the storage API (core.media): on a
    # filesystem storage one atomic rename into MEDIA_ROOT, elsewhere (S3) a save per file.
    staging = media.staging_root() / uuid.uuid4().hex
    staging.mkdir(parents=True)
    relative_dir = Path("recordings") / sha256[:2] / sha256
    try:
        original = staging / f"original{suffix}"
        _copy_upload(upload, original)
        read_path = original
        if file_format == "brainvision":
            unpacked = staging / "unpacked"
            unpacked.mkdir()
            read_path = _extract_brainvision(original, unpacked)
        table_path = None
        if marker_table is not None:
            table_suffix = recording_suffix(_clean_display_name(marker_table.name or ""))
            if table_suffix not in (".json", ".tsv"):
                raise UploadRejected(
                    "bad_field", "the marker table must be a .json or .tsv file", field="markers"
                )
            table_path = staging / f"markers{table_suffix}"
            _copy_upload(marker_table, table_path)
        raw = _read(
            read_path,
            file_format,
            table_path,
            board=board,
            display_name=display_name,
            staging=staging,
        )
        saps = _check_content(raw, game=game, expected_sfreq=expected_sfreq)
        game = saps[0].game  # what the markers say (checked equal to a game given)
        # normalised_raw.fif is the file the sandboxed read wrote and `raw` was loaded from
        if file_format == "brainvision":
            shutil.rmtree(staging / "unpacked")  # the zip is the original; the FIF is the copy
        report = {
            "checks": "passed",
            "channel_quality": channel_quality(raw),
            "timeline": marker_timeline(saps),
            "erp": error_minus_correct(raw),
            "dropped_markers": 0,
        }
        meas_date = raw.info.get("meas_date")
        n_errors = sum(1 for sap in saps if sap.is_error)
        with transaction.atomic():
            subject, _ = Subject.objects.get_or_create(code=subject_code)
            recording = Recording.objects.create(
                subject=subject,
                game=game,
                rig=rig,
                uploaded_by=user if getattr(user, "is_authenticated", False) else None,
                recorded_at=_known_date(meas_date, file_format),
                file_format=file_format,
                original_name=display_name,
                original=str(relative_dir / original.name),
                normalised=str(relative_dir / "normalised_raw.fif"),
                size_bytes=original.stat().st_size,
                sha256=sha256,
                sfreq=float(raw.info["sfreq"]),
                n_channels=len(raw.ch_names),
                channel_names=list(raw.ch_names),
                duration_s=float(raw.times[-1]),
                n_markers=len(saps),
                error_fraction=n_errors / len(saps),
                report=report,
            )
            # Our row was created, so no committed row owns files already stored there: they
            # are left over from a crash between storing and committing, and are replaced.
            media.store_folder(staging, relative_dir.as_posix())
            transaction.on_commit(lambda: logger.info("stored recording %s", recording.pk))
    except IntegrityError:
        existing = Recording.objects.filter(sha256=sha256).first()
        raise _duplicate(existing, rig, user, "at the same time by another request") from None
    except OSError as error:
        if not Recording.objects.filter(sha256=sha256).exists():
            media.delete_prefix(relative_dir.as_posix())
        raise UploadRejected(
            "storage_error", f"could not store the file: {error}", status=500
        ) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return recording


def _copy_upload(upload, target: Path) -> None:
    """Move a temporary upload into place (no copy), or stream it in chunks."""
    temporary = getattr(upload, "temporary_file_path", None)
    if temporary is not None:
        # Move while still open: closing a NamedTemporaryFile deletes it (Django's close then
        # ignores the missing file).
        shutil.move(temporary(), target)
        upload.close()
        return
    with open(target, "wb") as out:
        for chunk in upload.chunks():
            out.write(chunk)


def _sha256_of(upload) -> str:
    import hashlib

    digest = hashlib.sha256()
    for chunk in upload.chunks():
        digest.update(chunk)
    upload.seek(0)
    return digest.hexdigest()
