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

from core.api_edge import hash_token
from eeg.io import suffixes as recording_files
from eeg.io.suffixes import READ_SUFFIXES, recording_suffix
from recordings.models import GAMES, Recording, Rig, Subject

logger = logging.getLogger(__name__)


# Client file name suffix -> format name. The suffix is the only thing taken from the name.
def upload_suffixes() -> dict[str, str]:
    """The endings an upload may have -> format, from the one table of recording files
    (:func:`eeg.io.suffixes.upload_suffixes`): every recording that is one file, and
    ``.zip`` (format ``"zip"``) for one with its partners (a BrainVision ``.vhdr`` alone lacks
    its data), whose format is its main member's (:func:`_extract_zip`)."""
    return recording_files.upload_suffixes()


MAX_ZIP_MEMBERS = 8


def zip_max_ratio() -> float:
    """``ERRP_UPLOAD_ZIP_MAX_RATIO`` (20): most a zip's members may expand to, in total, per
    byte of the zip. EEG compresses 1.1-3x; a zip of zeros 1000x (a bomb, or a recording of
    flat channels that would still be stored at its expanded size)."""
    return float(os.environ.get("ERRP_UPLOAD_ZIP_MAX_RATIO", "20"))


def rig_quota_bytes() -> int:
    """``ERRP_RIG_STORAGE_QUOTA_MB`` (20480 = 20 GiB): most bytes one rig's recordings may
    occupy in storage (original and normalised copy together); 0 = no limit."""
    return int(float(os.environ.get("ERRP_RIG_STORAGE_QUOTA_MB", "20480")) * 1024**2)


def storage_quota_bytes() -> int:
    """``ERRP_STORAGE_QUOTA_MB`` (204800 = 200 GiB): most bytes all recordings together may
    occupy; 0 = no limit."""
    return int(float(os.environ.get("ERRP_STORAGE_QUOTA_MB", "204800")) * 1024**2)


def storage_min_free_bytes() -> int:
    """``ERRP_STORAGE_MIN_FREE_MB`` (1024): on a filesystem storage, an upload is refused
    when storing it would leave less than this free on the disk (the database, the logs and
    the other apps need room too)."""
    return int(float(os.environ.get("ERRP_STORAGE_MIN_FREE_MB", "1024")) * 1024**2)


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
    events: dict | None = None
    """The file's events with counts (description -> count), for a file whose events need a
    mapping: the client shows them and asks which are errors and which correct."""

    def __str__(self) -> str:
        return self.message

    def as_json(self) -> dict:
        body = {"error": self.code, "field": self.field, "message": self.message}
        if self.existing is not None and self.existing_visible:
            body["recording"] = self.existing.pk
            body["recording_url"] = f"/recordings/{self.existing.pk}/"
        if self.events is not None:
            body["events"] = self.events
        return body


def _duplicate(
    existing: Recording | None, rig: Rig | None, user, when: str, *, what: str = "this file"
) -> UploadRejected:
    """The 409 for a file (or session) stored before; names the recording only to a caller
    who may see it."""
    visible = existing is not None and (
        bool(getattr(user, "is_staff", False)) or (rig is not None and existing.rig_id == rig.pk)
    )
    where = f"recording {existing.pk}" if visible else "by another rig"
    if visible and what != "this file":
        where += f", {existing.file_format} file {existing.original_name!r}"
    return UploadRejected(
        "duplicate",
        f"{what} was uploaded {when} ({where})",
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


def _too_large(limit: int) -> UploadRejected:
    return UploadRejected(
        "too_large",
        f"the zip expands to more than the {limit / 1024**2:.0f} MiB upload limit",
        status=413,
    )


def _too_compressed(ratio: float) -> UploadRejected:
    return UploadRejected(
        "bad_archive",
        f"the zip expands more than {ratio:g} times its size: refused (a recording does not "
        "compress that well; send it unzipped or in a compact format)",
    )


def _extract_zip(archive: Path, into: Path) -> tuple[str, str]:
    """Unpack a recording and its partners (a BrainVision triplet, an EEGLAB ``.set`` and its
    ``.fdt``, a BIDS recording and its side-cars) from a zip into ``into``, flat; return the
    main member's name and format (the one member whose ending is a recording's, by
    :data:`eeg.io.suffixes.READ_SUFFIXES`).

    The budget is what the members really expand to together, whatever their headers say:
    at most :func:`zip_max_ratio` times the zip and the upload limit.
    """
    limit = settings.RECORDINGS_MAX_UPLOAD_BYTES
    ratio = zip_max_ratio()
    allowed = min(limit, int(ratio * max(archive.stat().st_size, 1)))
    try:
        with zipfile.ZipFile(archive) as zf:
            members = [m for m in zf.infolist() if not m.is_dir()]
            if len(members) > MAX_ZIP_MEMBERS:
                raise UploadRejected(
                    "bad_archive",
                    f"the zip holds {len(members)} files; expected one recording and its partners",
                )
            declared = sum(m.file_size for m in members)
            if declared > limit:
                raise _too_large(limit)
            if declared > allowed:
                raise _too_compressed(ratio)
            budget = allowed
            names: set[str] = set()
            for member in members:
                # Flatten: names from the archive never choose where files go.
                name = _clean_display_name(member.filename)
                if name in (".", "..") or name.startswith(".") or name.lower() in names:
                    raise UploadRejected(
                        "bad_archive",
                        f"the zip holds a member named {name[:60]!r} (hidden, or twice): refused",
                    )
                names.add(name.lower())
                with zf.open(member) as source, open(into / name, "wb") as out:
                    while chunk := source.read(1024 * 1024):
                        budget -= len(chunk)
                        if budget < 0:
                            raise _too_large(limit) if allowed == limit else _too_compressed(ratio)
                        out.write(chunk)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError):
        raise UploadRejected("not_eeg", "the .zip file is not a valid zip archive") from None
    except (OSError, RuntimeError) as error:  # e.g. an encrypted member, a CRC error
        logger.info("zip upload refused: %s", error)
        raise UploadRejected("bad_archive", "the zip could not be unpacked") from None
    mains = sorted(p.name for p in into.iterdir() if recording_suffix(p.name) in READ_SUFFIXES)
    if len(mains) != 1:
        with_partners = [s for f in recording_files.FILE_FORMATS if f.partners for s in f.suffixes]
        raise UploadRejected(
            "bad_archive",
            f"the zip must hold exactly one recording (e.g. {' or '.join(with_partners)}) with "
            f"its partners, found {len(mains)}",
        )
    return mains[0], READ_SUFFIXES[recording_suffix(mains[0])]


def _public_problem(problem: str, *private: Path) -> str:
    """A problem text fit for the client: no server path, printable, short."""
    for path in sorted((str(p) for p in private), key=len, reverse=True):
        problem = problem.replace(path + os.sep, "").replace(path, "")
    problem = "".join(ch for ch in problem if ch.isprintable())
    return problem if len(problem) <= 300 else problem[:297] + "..."


def _read(
    folder: Path,
    name: str,
    file_format: str,
    marker_table: Path | None,
    *,
    board: str | None,
    display_name: str,
    staging: Path,
) -> dict:
    """Read, validate and summarise ``folder/name`` in the confined reader child
    (:mod:`recordings.sandbox`); map its outcome to rejections; return its summary.

    Only ErrP Lab's own messages (an :class:`eeg.io.RecordingError`'s problem) reach the
    client, naming the upload (and its member, for a zip) and never a server path.
    """
    from recordings.sandbox import read_timeout_s, read_upload

    kwargs = {"markers": str(marker_table)} if marker_table is not None else {}
    fmt = READ_SUFFIXES.get(recording_suffix(name))
    if board and fmt == "csv" and recording_files.csv_dialect(folder / name) == "brainflow":
        kwargs["board"] = board  # BrainFlow CSVs (not OpenViBE's) do not say which board wrote them
    outcome = read_upload(folder, name, kwargs)
    logger.info("upload %s read: %s, the reader's peak %.1f MiB above its start", display_name,
                outcome.kind, outcome.peak_bytes / 1024**2)  # fmt: skip
    if outcome.kind == "recording_error":
        if outcome.detail:
            logger.info("upload %s: the reader said: %s", display_name, outcome.detail)
        part = display_name
        zipped = recording_suffix(display_name) == recording_files.ZIP_SUFFIX
        if zipped and outcome.part and outcome.part != name:
            part = f"{display_name} ({_clean_display_name(outcome.part)})"
        elif zipped and outcome.part:
            part = f"{display_name} ({name})"
        problem = _public_problem(outcome.message, folder, staging)
        raise UploadRejected("invalid_recording", f"{part}: {problem}")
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
    if outcome.kind == "confinement":
        logger.error("upload %s refused: the reader cannot be confined (%s)", display_name,
                     outcome.message)  # fmt: skip
        raise UploadRejected(
            "unavailable",
            "this server cannot read uploaded files safely right now (no reader confinement); "
            "the operator has been told",
            status=503,
        )
    if outcome.kind != "ok":
        # A third-party reader choking on hostile bytes; its text may hold server paths or
        # file contents: logged here, never sent back.
        logger.info("upload %s: the %s reader failed: %s", display_name, file_format, outcome)
        raise UploadRejected(
            "not_eeg",
            f"not a readable {file_format.upper()} recording: the file could not be parsed",
        )
    summary = outcome.summary
    summary["report"]["read"] = {"reader_peak_mib": round(outcome.peak_bytes / 1024**2, 1)}
    return summary


def _known_channel_names() -> set[str]:
    import mne

    return {name.lower() for name in mne.channels.make_standard_montage("colin27_1005").ch_names}


GAME_FROM_MARKERS = "auto"
"""The ``game`` of an upload that lets the markers say which game was played."""


def _check_content(summary: dict, *, game: str, expected_sfreq: float | None) -> str:
    """Check what the reader found against what the upload said; return the game (``""``
    for a recording without SAP markers: its events are mapped, :func:`_events_facts`)."""
    sfreq = float(summary["sfreq"])
    if expected_sfreq is not None and abs(sfreq - expected_sfreq) > 1e-6:
        raise UploadRejected(
            "sfreq_mismatch",
            f"the file is sampled at {sfreq:g} Hz, the upload said {expected_sfreq:g} Hz",
            field="sfreq",
        )
    known = _known_channel_names()
    unknown = [name for name in summary["eeg_names"] if name.lower() not in known]
    if unknown:
        shown = ", ".join(_clean_display_name(name)[:20] for name in unknown[:10])
        raise UploadRejected("unknown_channels", f"channel names not in the 10-05 system: {shown}")
    if not summary["n_markers"]:
        return ""
    games = list(summary["games"])
    if game == GAME_FROM_MARKERS:
        if len(games) != 1:
            raise UploadRejected(
                "several_games",
                f"the markers are from {', '.join(games)}: a recording holds one game",
                field="game",
            )
        return games[0]
    if games != [game]:
        raise UploadRejected(
            "game_mismatch",
            f"the markers are from {', '.join(games)}, the upload said {game}",
            field="game",
        )
    return game


def _mapping_of(error_events: str | None, correct_events: str | None, task: str | None, game: str):
    """The upload's :class:`eeg.events.EventMapping` and task (``(None, None)`` without a
    mapping), or a rejection naming the field."""
    from eeg.events import EventMapping, check_task

    error_events = (error_events or "").strip() or None
    correct_events = (correct_events or "").strip() or None
    task = (task or "").strip() or None
    if error_events is None and correct_events is None:
        if task is not None:
            raise UploadRejected(
                "bad_field",
                "task names the task of a recording whose events are mapped: give "
                "error_events and correct_events too (ErrP Lab's own markers carry their game)",
                field="task",
            )
        return None, None
    for name, value, other in (
        ("error_events", error_events, "correct_events"),
        ("correct_events", correct_events, "error_events"),
    ):
        if value is None:
            raise UploadRejected(
                "bad_field",
                f"{other} needs {name} too (which events are the other class)",
                field=name,
            )
    if game != GAME_FROM_MARKERS:
        raise UploadRejected(
            "bad_field",
            "game applies to ErrP Lab's own markers; a recording with mapped events belongs "
            "to a task (the field 'task') instead",
            field="game",
        )
    for name, value in (("error_events", error_events), ("correct_events", correct_events)):
        if len(value) > 1000:
            raise UploadRejected("bad_field", f"{name} is longer than 1000 characters", field=name)
        if any(not ch.isprintable() for ch in value):
            raise UploadRejected("bad_field", f"{name} holds a control character", field=name)
    try:
        mapping = EventMapping.parse(error_events, correct_events)
    except ValueError as error:
        text = (
            str(error)
            .replace("--error-events", "error_events")
            .replace("--correct-events", "correct_events")
        )
        field = "correct_events" if text.startswith("correct_events") else "error_events"
        raise UploadRejected("bad_mapping", text, field=field) from None
    if len(mapping.error) + len(mapping.correct) > 100:
        raise UploadRejected("bad_mapping", "at most 100 event codes in all", field="error_events")
    if task is not None:
        try:
            check_task(task)
        except ValueError as error:
            raise UploadRejected("bad_field", str(error), field="task") from None
    return mapping, task


SIMULATOR_DESCRIPTION = (
    r"simulated observer (?P<subject>\S+) \(seed (?P<seed>\d+)\), montage (?P<montage>\S+)"
)
"""What :mod:`eeg.simulate` writes into ``raw.info["description"]`` after its prefix."""


def _provenance(description: str | None, simulated: bool | None, display_name: str):
    """``(simulated, provenance)`` from the file's description and the uploader's word."""
    import re

    from eeg.simulate import is_simulated

    description = "".join(ch for ch in (description or "") if ch.isprintable())[:500]
    from_file = is_simulated(description)
    if from_file and simulated is False:
        raise UploadRejected(
            "bad_field",
            f"{display_name}: the file says ErrP Lab's simulator wrote it ({description[:80]!r}); "
            "the upload said simulated=false",
            field="simulated",
        )
    provenance: dict = {"source": "file" if from_file else "uploader" if simulated else "none"}
    if description:
        provenance["description"] = description
    match = re.search(SIMULATOR_DESCRIPTION, description) if from_file else None
    if match:
        provenance["simulator"] = {
            "subject": match["subject"],
            "seed": int(match["seed"]),
            "montage": match["montage"].rstrip(","),
        }
    return bool(from_file or simulated), provenance


def _events_facts(
    normalised: Path,
    summary: dict,
    *,
    mapping,
    task: str | None,
    display_name: str,
    simulated: bool | None,
) -> dict:
    """What the normalised copy says beyond the reader's summary: the file's events (and
    their labels under ``mapping``), the fingerprint (:mod:`recordings.fingerprint`) and
    the provenance. The copy is ErrP Lab's own FIF, read lazily (its events, the sketch's
    samples).

    Raises
    ------
    UploadRejected
        No SAP markers and no mapping (the message lists the file's events with counts,
        and ``events`` holds them); a mapping for a file with SAP markers; a bad mapping
        (an unknown event, overlapping classes, a class with no epochs), naming the event.
    """
    import mne

    from eeg.events import _grouped_counts, format_event_counts, task_from_filename
    from eeg.io.base import RecordingError
    from eeg.preprocessing import PreprocessingSettings
    from recordings import fingerprint

    raw = mne.io.read_raw_fif(normalised, preload=False, verbose="error")
    try:
        events = _file_events(raw)
        facts: dict = {}
        counts = _grouped_counts(desc for _, desc in events)
        if mapping is None and not summary["n_markers"] and not counts:
            raise UploadRejected(
                "no_markers",
                f"{display_name}: no events at all (no ErrP Lab sap/v1 marker, no annotation, "
                "no stim-channel trigger): there is nothing to label, so nothing to decode",
                events={},
            )
        if mapping is None and not summary["n_markers"]:
            shown = {name[:100]: n for name, n in list(counts.items())[:100]}
            raise UploadRejected(
                "no_markers",
                f"{display_name}: no ErrP Lab markers (sap/v1); its events: "
                f"{format_event_counts(counts, limit=20)}. Say which are errors and which "
                "are correct (error_events, correct_events: comma-separated codes as the "
                "file has them, * patterns allowed) and name its task",
                field="error_events",
                events=shown,
            )
        if mapping is not None and summary["n_markers"]:
            raise UploadRejected(
                "bad_mapping",
                f"{display_name}: the file carries ErrP Lab markers (sap/v1, game "
                f"{', '.join(summary['games'])}): their outcomes are the labels, so leave "
                "error_events and correct_events empty",
                field="error_events",
            )
        if mapping is not None:
            try:
                labelled = mapping.label_events(events, path=display_name)
            except RecordingError as error:
                problem = "".join(ch for ch in error.problem if ch.isprintable())
                field = "correct_events" if problem.startswith("correct ") else "error_events"
                raise UploadRejected(
                    "bad_mapping", f"{display_name}: {problem}"[:800], field=field
                ) from None
            window = PreprocessingSettings()
            duration = raw.n_times / float(raw.info["sfreq"])
            for label, name, patterns in (
                (1, "error", mapping.error),
                (0, "correct", mapping.correct),
            ):
                of_class = [e for e in labelled if e.label == label]
                complete = [
                    e
                    for e in of_class
                    if e.onset + window.window_start >= 0 and e.onset + window.tmax <= duration
                ]
                if not complete:
                    why = (
                        f"its {len(of_class)} event(s) lie too near the start or end of the "
                        f"data for the {window.window_start:g} to {window.tmax:g} s epoch"
                        if of_class
                        else "no event"
                    )
                    raise UploadRejected(
                        "bad_mapping",
                        f"{display_name}: the {name} class "
                        f"({', '.join(map(repr, patterns))}) has no epochs: {why}",
                        field="error_events" if label else "correct_events",
                    )
            facts["n_markers"] = len(labelled)
            facts["error_fraction"] = sum(e.label for e in labelled) / len(labelled)
            facts["task"] = task or task_from_filename(display_name)
            facts["event_mapping"] = mapping.to_dict()
        facts["fingerprint"], facts["signal_sketch"] = fingerprint.compute(
            raw, [onset for onset, _ in events]
        )
        facts["simulated"], facts["provenance"] = _provenance(
            raw.info.get("description"), simulated, display_name
        )
        facts["event_counts"] = {name[:100]: n for name, n in list(counts.items())[:100]}
        return facts
    finally:
        raw.close()


def _file_events(raw) -> list[tuple[float, str]]:
    from eeg.events import file_events

    return file_events(raw)


def _lock_fingerprint(fingerprint: str) -> None:
    """Serialise, until the transaction ends, the uploads of one fingerprint, so two copies
    of a session sent at once are not both stored: on PostgreSQL a transaction-level
    advisory lock; SQLite's writers take turns already (its transactions begin IMMEDIATE)."""
    from django.db import connection

    if connection.vendor == "postgresql":
        key = int(fingerprint[:15], 16)  # 60 bits: a bigint
        with connection.cursor() as cursor:
            cursor.execute("SELECT pg_advisory_xact_lock(%s)", [key])


def _same_session(facts: dict, sfreq: float, duration_s: float) -> Recording | None:
    """The stored recording that is a copy of this session (same fingerprint and sketch)."""
    from recordings.fingerprint import LENGTH_SLACK_S, same_session

    candidates = Recording.objects.filter(
        fingerprint=facts["fingerprint"],
        duration_s__gte=duration_s - LENGTH_SLACK_S,
        duration_s__lte=duration_s + LENGTH_SLACK_S,
    ).order_by("pk")
    for candidate in candidates.iterator():
        if same_session(candidate.signal_sketch, facts["signal_sketch"], sfreq):
            return candidate
    return None


def _stored_bytes(rig: Rig | None) -> tuple[int, int]:
    """``(bytes the rig's recordings occupy, bytes all recordings occupy)``."""
    from django.db.models import Sum

    total = Recording.objects.aggregate(n=Sum("stored_bytes"))["n"] or 0
    mine = 0
    if rig is not None:
        mine = Recording.objects.filter(rig=rig).aggregate(n=Sum("stored_bytes"))["n"] or 0
    return int(mine), int(total)


def _check_quota(rig: Rig | None, adding: int, *, where: Path | None = None) -> None:
    """Refuse (507) an upload that would take the rig, all recordings or the disk past its
    limit; ``adding`` is what storing it would add (an estimate before it is read, the real
    size before it is stored)."""
    mine, total = _stored_bytes(rig)
    rig_quota, quota = rig_quota_bytes(), storage_quota_bytes()
    mib = 1024**2
    if rig is not None and rig_quota and mine + adding > rig_quota:
        raise UploadRejected(
            "quota_exceeded",
            f"this rig's recordings occupy {mine / mib:.0f} MiB of its {rig_quota / mib:.0f} MiB "
            f"quota; this upload needs {adding / mib:.1f} MiB more. Ask the lab to raise "
            "ERRP_RIG_STORAGE_QUOTA_MB or remove old sessions",
            status=507,
        )
    if quota and total + adding > quota:
        raise UploadRejected(
            "quota_exceeded",
            "the platform's storage quota for recordings is used up; ask the lab to raise "
            "ERRP_STORAGE_QUOTA_MB or remove old sessions",
            status=507,
        )
    if where is not None:
        free = shutil.disk_usage(where).free
        if free - adding < storage_min_free_bytes():
            raise UploadRejected(
                "quota_exceeded",
                "the server's disk is too full to store this recording; the lab has to make room",
                status=507,
            )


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
    error_events: str | None = None,
    correct_events: str | None = None,
    task: str | None = None,
    simulated: bool | None = None,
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
    error_events, correct_events : str or None
        For a file whose events are not ErrP Lab markers: which of its events are errors
        and which correct (comma-separated codes as the file has them, ``*`` patterns; see
        :mod:`eeg.events`), stored with the recording (``event_mapping``). Without them
        such a file is refused (``no_markers``) with its events and their counts.
    task : str or None
        The task of such a recording (``"oddball"``; default: the file name's BIDS
        ``task-<label>``, else ``"custom"``).
    simulated : bool or None
        The uploader's word that the session is simulated (the file's description says so
        for ErrP Lab's simulator, whatever the uploader says; ``False`` for such a file is
        refused).

    Raises
    ------
    UploadRejected
        With a code and a message naming the problem; nothing is stored. A 409 for a file
        stored before, or for a copy of a stored session in any format (same signals within
        0.1 µV and the same events, :mod:`recordings.fingerprint`), naming the first when
        the caller may see it. A 507 when the
        rig's or the platform's storage quota (:func:`rig_quota_bytes`,
        :func:`storage_quota_bytes`) would be passed, checked before anything is stored.
    """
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
    mapping, task = _mapping_of(error_events, correct_events, task, game)
    display_name = _clean_display_name(upload.name or "")
    suffix = recording_suffix(display_name)
    file_format = upload_suffixes().get(suffix)
    if file_format is None:
        raise UploadRejected(
            "unsupported_format",
            f"files ending in '{suffix or display_name}' are not EEG recordings ErrP Lab reads "
            f"({recording_files.upload_help()})",
        )
    sha256 = getattr(upload, "sha256", None) or _sha256_of(upload)
    existing = Recording.objects.filter(sha256=sha256).first()
    if existing is not None:
        raise _duplicate(existing, rig, user, "before")

    from core import media

    upload_size = int(getattr(upload, "size", 0) or 0)
    # Before anything is copied: the upload itself and its normalised copy (float32 of what
    # is often 16-bit data: about twice the data) must fit.
    _check_quota(rig, 3 * upload_size)

    # Assembled in a local folder, stored through the storage API (core.media): on a
    # filesystem storage one atomic rename into MEDIA_ROOT, elsewhere (S3) a save per file.
    staging = media.staging_root() / uuid.uuid4().hex
    staging.mkdir(parents=True)
    relative_dir = Path("recordings") / sha256[:2] / sha256
    try:
        original = staging / f"original{suffix}"
        _copy_upload(upload, original)
        # The reader's private folder: the upload's own files and nothing else (the reader
        # child is confined to it, recordings.sandbox); it writes into its .out/ only.
        folder = staging / "reader"
        folder.mkdir(mode=0o700)
        if file_format == "zip":
            name, file_format = _extract_zip(original, folder)
        else:
            name = original.name
            os.link(original, folder / name)  # read-only to the reader: a link, not a copy
        table_path = None
        if marker_table is not None:
            table_suffix = recording_suffix(_clean_display_name(marker_table.name or ""))
            if table_suffix not in (".json", ".tsv"):
                raise UploadRejected(
                    "bad_field", "the marker table must be a .json or .tsv file", field="markers"
                )
            table_path = folder / f".markers{table_suffix}"
            _copy_upload(marker_table, table_path)
        summary = _read(
            folder,
            name,
            file_format,
            table_path,
            board=board,
            display_name=display_name,
            staging=staging,
        )
        game = _check_content(summary, game=game, expected_sfreq=expected_sfreq)
        from recordings.sandbox import output_path

        normalised = staging / "normalised_raw.fif"
        os.replace(output_path(folder), normalised)
        shutil.rmtree(folder)  # the zip (or the file) is the original; the FIF is the copy
        facts = _events_facts(
            normalised, summary, mapping=mapping, task=task, display_name=display_name,
            simulated=simulated,
        )  # fmt: skip
        sfreq, duration_s = float(summary["sfreq"]), float(summary["duration_s"])
        copy_of = _same_session(facts, sfreq, duration_s)
        if copy_of is not None:
            raise _duplicate(copy_of, rig, user, "before", what="this session")
        stored_bytes = original.stat().st_size + normalised.stat().st_size
        _check_quota(rig, stored_bytes, where=staging if media.is_local() else None)
        meas_date = summary["meas_date"] and datetime.fromisoformat(summary["meas_date"])
        with transaction.atomic():
            if rig is not None:  # one upload of a rig at a time past the quota check
                Rig.objects.select_for_update().filter(pk=rig.pk).first()
                _check_quota(rig, stored_bytes)
            _lock_fingerprint(facts["fingerprint"])  # one upload of a montage at a time
            copy_of = _same_session(facts, sfreq, duration_s)  # one that came meanwhile
            if copy_of is not None:
                raise _duplicate(copy_of, rig, user, "at the same time", what="this session")
            subject, _ = Subject.objects.get_or_create(code=subject_code)
            n_markers = int(facts.get("n_markers", summary["n_markers"]))
            recording = Recording.objects.create(
                subject=subject,
                game=game,
                rig=rig,
                uploaded_by=user if getattr(user, "is_authenticated", False) else None,
                recorded_at=_known_date(meas_date, file_format),
                file_format=file_format,
                original_name=display_name,
                original=str(relative_dir / original.name),
                normalised=str(relative_dir / normalised.name),
                size_bytes=original.stat().st_size,
                stored_bytes=stored_bytes,
                sha256=sha256,
                sfreq=float(summary["sfreq"]),
                n_channels=len(summary["ch_names"]),
                channel_names=list(summary["ch_names"]),
                duration_s=float(summary["duration_s"]),
                n_markers=n_markers,
                error_fraction=float(
                    facts.get("error_fraction", int(summary["n_errors"]) / max(n_markers, 1))
                ),
                report={**summary["report"], "event_counts": facts["event_counts"]},
                task=facts.get("task", ""),
                event_mapping=facts.get("event_mapping"),
                fingerprint=facts["fingerprint"],
                signal_sketch=facts["signal_sketch"],
                simulated=facts["simulated"],
                provenance=facts["provenance"],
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
        logger.warning("upload %s: storing failed: %s", display_name, error)
        raise UploadRejected(
            "storage_error", "could not store the file (a server-side storage error)", status=500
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


def recording_fingerprint_backfill(recording: Recording) -> Recording:
    """Compute the fingerprint, signal sketch and provenance of a recording stored before
    uploads computed them (from its normalised copy, read lazily) and save them; the
    recording's own ``simulated`` is kept when already set.

    Raises
    ------
    OSError
        The stored copy cannot be read (the recording is left as it was).
    """
    import mne

    from core import media
    from eeg.simulate import is_simulated
    from recordings import fingerprint

    with media.local_copy(recording.normalised.name) as path:
        raw = mne.io.read_raw_fif(path, preload=False, verbose="error")
        try:
            onsets = [onset for onset, _ in _file_events(raw)]
            recording.fingerprint, recording.signal_sketch = fingerprint.compute(raw, onsets)
            description = raw.info.get("description")
        finally:
            raw.close()
    if not recording.provenance:
        simulated, recording.provenance = _provenance(description, None, recording.original_name)
        recording.simulated = recording.simulated or simulated
    elif is_simulated(description):
        recording.simulated = True
    Recording.objects.filter(pk=recording.pk).update(
        fingerprint=recording.fingerprint,
        signal_sketch=recording.signal_sketch,
        simulated=recording.simulated,
        provenance=recording.provenance,
    )
    return recording


def recordings_fingerprint_missing(ids=None) -> list[int]:
    """Backfill (:func:`recording_fingerprint_backfill`) the recordings ``ids`` (all when
    None) that have no fingerprint; return the ids that could not be read."""
    rows = Recording.objects.filter(fingerprint="")
    if ids is not None:
        rows = rows.filter(pk__in=list(ids))
    unreadable = []
    for recording in rows.order_by("pk").iterator():
        try:
            recording_fingerprint_backfill(recording)
        except Exception as error:  # noqa: BLE001 - a lost or broken old file blocks nothing
            logger.warning("recording %s: no fingerprint (%r)", recording.pk, error)
            unreadable.append(recording.pk)
    return unreadable
