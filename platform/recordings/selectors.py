"""Reads of the recordings app."""

from __future__ import annotations

from django.db.models import Q

from core.api_edge import hash_token
from recordings.models import Recording, Rig, subject_code_validator

MAX_LIST = 500
"""Most recordings one list answer holds."""
LIST_FIELDS = ("subject", "task", "format", "limit")
"""The query parameters of ``GET /api/recordings/``."""


class RecordingFilterError(ValueError):
    """A bad filter of a recordings list; ``field`` names the parameter."""

    def __init__(self, message: str, field: str):
        super().__init__(message)
        self.field = field


def recording_filters(query) -> tuple[dict, int]:
    """``(filters, limit)`` of a list request's query (``subject``, ``task``, ``format``,
    ``limit``); raises :class:`RecordingFilterError` for anything else, a value given twice
    or a malformed one (an id, a rig, a path in the query are refused, never ignored)."""
    from eeg.events import TASK_RE
    from recordings.services import upload_suffixes

    unknown = sorted(set(query) - set(LIST_FIELDS))
    if unknown:
        raise RecordingFilterError(
            f"unknown parameter(s) {', '.join(u[:40] for u in unknown)}; filters are "
            f"{', '.join(LIST_FIELDS)}",
            unknown[0][:40],
        )
    for name in LIST_FIELDS:
        if len(query.getlist(name)) > 1:
            raise RecordingFilterError(f"{name} is given more than once", name)
    filters: dict = {}
    subject = query.get("subject", "")
    if subject:
        try:
            subject_code_validator(subject)
        except Exception:  # noqa: BLE001 - ValidationError
            raise RecordingFilterError(
                "subject must be a code of 1-32 letters, digits, '_' or '-'", "subject"
            ) from None
        filters["subject"] = subject
    task = query.get("task", "")
    if task:
        if not TASK_RE.match(task):
            raise RecordingFilterError(
                "task must be a game or a task name (letters, digits, '_ . -')", "task"
            )
        filters["task"] = task
    file_format = query.get("format", "")
    if file_format:
        formats = sorted(set(upload_suffixes().values()))
        if file_format not in formats:
            raise RecordingFilterError(f"format must be one of {', '.join(formats)}", "format")
        filters["file_format"] = file_format
    text = query.get("limit", "200")
    if not text.isdigit() or not 1 <= int(text) <= MAX_LIST:
        raise RecordingFilterError(f"limit must be an integer in [1, {MAX_LIST}]", "limit")
    return filters, int(text)


def _filtered(recordings, *, subject=None, task=None, game=None, file_format=None):
    if subject:
        recordings = recordings.filter(subject__code=subject)
    if task:
        recordings = recordings.filter(Q(game=task) | Q(game="", task=task))
    if game:
        recordings = recordings.filter(game=game)
    if file_format:
        recordings = recordings.filter(file_format=file_format)
    return recordings


def recordings_visible_to(caller, **filters):
    """Staff (a session, or a jobs-API token acting with its staff user's rights) see every
    recording; a rig only those it uploaded. ``filters``: ``subject``, ``task`` (a game or
    a dataset's task), ``game``, ``file_format``."""
    recordings = Recording.objects.select_related("subject", "rig")
    if caller.is_staff:
        return _filtered(recordings, **filters)
    if caller.rig is not None:
        return _filtered(recordings.filter(rig=caller.rig), **filters)
    return recordings.none()


def recording_list(
    *,
    game: str | None = None,
    subject: str | None = None,
    task: str | None = None,
    file_format: str | None = None,
):
    """The recordings for the staff list (in the model's order), without the large fields
    the list never shows (the session report, tens of kilobytes a
    recording, and the fingerprint's signal sketch)."""
    recordings = Recording.objects.select_related("subject", "rig").defer("report", "signal_sketch")
    return _filtered(recordings, subject=subject, task=task, game=game, file_format=file_format)


def recording_tasks() -> list[str]:
    """The tasks of stored recordings that are not games, sorted (for the list's filter)."""
    return sorted(set(Recording.objects.exclude(task="").values_list("task", flat=True).distinct()))


def is_active_rig_token(*, token: str) -> bool:
    """Whether ``token`` is the token of an active rig.

    Reads only (unlike :func:`recordings.services.rig_authenticate`, it records no use):
    the request-body check (:mod:`core.body_limits`) asks it before a byte of an upload is
    read.

    Parameters
    ----------
    token : str
        The token as presented, in clear text.

    Returns
    -------
    bool
        True when an active rig's stored hash is the token's; one ``EXISTS`` query.
    """
    return Rig.objects.filter(token_hash=hash_token(token), active=True).exists()


def recordings_exist() -> bool:
    """Whether any recording is stored (one ``EXISTS`` query).

    Returns
    -------
    bool
        False on a platform with no sessions yet (``manage.py seed_demo_lab`` seeds one).
    """
    return Recording.objects.exists()


def any_recording_not_of_rig(ids, *, rig: Rig) -> bool:
    """Whether any of the recordings ``ids`` was not uploaded by ``rig``.

    Parameters
    ----------
    ids : iterable of int
        Recording ids (an id of no stored recording counts for nothing).
    rig : recordings.models.Rig
        The rig asking (e.g. for a job's decoder model trained on these recordings).

    Returns
    -------
    bool
        True when one of them is another rig's or no rig's (a staff upload); one ``EXISTS``
        query.
    """
    return Recording.objects.filter(pk__in=ids).exclude(rig=rig).exists()


def recording_signal_facts(ids):
    """The sampling rate, channels and file name of the recordings ``ids``, by id.

    Parameters
    ----------
    ids : iterable of int
        Recording ids.

    Returns
    -------
    QuerySet of recordings.models.Recording
        Only ``pk``, ``sfreq``, ``channel_names`` and ``original_name`` loaded, in id order;
        one query when iterated. What a decoder job checks its band and channels against.
    """
    return (
        Recording.objects.filter(pk__in=ids)
        .order_by("pk")
        .only("pk", "sfreq", "channel_names", "original_name")
    )


def recording_games_and_subjects(ids) -> list[tuple[str, str]]:
    """``(game, subject code)`` of each of the recordings ``ids`` (one query).

    Parameters
    ----------
    ids : iterable of int
        Recording ids.

    Returns
    -------
    list of (str, str)
        One pair per recording, unordered; the game is ``""`` for a dataset's own task.
    """
    return list(Recording.objects.filter(pk__in=ids).values_list("game", "subject__code"))


def dataset_task_recordings(ids) -> list[tuple[int, str]]:
    """``(id, task)`` of those of the recordings ``ids`` that are of a dataset's own task,
    not of one of ErrP Lab's games (one query).

    Parameters
    ----------
    ids : iterable of int
        Recording ids.

    Returns
    -------
    list of (int, str)
        Recordings without a game, unordered; the task may be ``""`` (unnamed).
    """
    return list(Recording.objects.filter(pk__in=ids, game="").values_list("pk", "task"))


def recordings_by_subject_and_task(ids) -> list[Recording]:
    """The recordings ``ids`` with their subjects, in the order a job loads them.

    Parameters
    ----------
    ids : iterable of int
        Recording ids.

    Returns
    -------
    list of recordings.models.Recording
        Ordered by subject code, game, task and id, each with its ``subject`` loaded (one
        query).
    """
    return list(
        Recording.objects.filter(pk__in=ids)
        .select_related("subject")
        .order_by("subject__code", "game", "task", "pk")
    )


def recording_subjects_and_tasks(*, games_only: bool = False) -> list[tuple[int, str, str, str]]:
    """``(id, subject code, game, task)`` of every stored recording, by id (one query).

    Parameters
    ----------
    games_only : bool, optional
        Only the recordings of ErrP Lab's games (leave out a dataset's own tasks).

    Returns
    -------
    list of (int, str, str, str)
        In id order; ``game`` is ``""`` for a dataset's own task, ``task`` ``""`` for most
        game sessions.
    """
    recordings = Recording.objects.order_by("pk")
    if games_only:
        recordings = recordings.exclude(game="")
    return list(recordings.values_list("pk", "subject__code", "game", "task"))


def overlapping_recordings(ids) -> list[tuple[Recording, Recording]]:
    """Pairs ``(first, copy)`` among the recordings ``ids`` that are one session (same
    fingerprint and signal sketch, :mod:`recordings.fingerprint`), e.g. the FIF and the
    BrainVision copy of a session stored before the platform refused copies."""
    from recordings.fingerprint import LENGTH_SLACK_S, same_session

    rows = list(
        Recording.objects.filter(pk__in=ids)
        .exclude(fingerprint="")
        .order_by("pk")
        .only("pk", "fingerprint", "signal_sketch", "sfreq", "duration_s", "original_name")
    )
    by_key: dict[str, list[Recording]] = {}
    for row in rows:
        by_key.setdefault(row.fingerprint, []).append(row)
    pairs = []
    for group in by_key.values():
        for index, later in enumerate(group):
            for earlier in group[:index]:
                if abs(earlier.duration_s - later.duration_s) <= LENGTH_SLACK_S and same_session(
                    earlier.signal_sketch, later.signal_sketch, later.sfreq
                ):
                    pairs.append((earlier, later))
                    break
    return pairs


def recording_as_json(recording: Recording) -> dict:
    return {
        "id": recording.pk,
        "subject": recording.subject.code,
        "game": recording.game or None,
        "task": recording.task_name,
        "event_mapping": recording.event_mapping,
        "rig": recording.rig.name if recording.rig else None,
        "format": recording.file_format,
        "original_name": recording.original_name,
        "sha256": recording.sha256,
        "fingerprint": recording.fingerprint or None,
        "size_bytes": recording.size_bytes,
        "sfreq": recording.sfreq,
        "n_channels": recording.n_channels,
        "channels": recording.channel_names,
        "duration_s": round(recording.duration_s, 3),
        "n_markers": recording.n_markers,
        "error_fraction": round(recording.error_fraction, 4),
        "simulated": recording.simulated,
        "provenance": recording.provenance or {},
        "recorded_at": recording.recorded_at.isoformat() if recording.recorded_at else None,
        "uploaded_at": recording.uploaded_at.isoformat(),
        "url": f"/recordings/{recording.pk}/",
        "file_url": f"/api/recordings/{recording.pk}/file",
    }
