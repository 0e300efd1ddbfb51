"""Reads of the recordings app."""

from __future__ import annotations

from recordings.models import Recording


def recordings_visible_to(caller):
    """Staff see every recording; a rig only those it uploaded."""
    recordings = Recording.objects.select_related("subject", "rig")
    if caller.is_staff:
        return recordings
    if caller.rig is not None:
        return recordings.filter(rig=caller.rig)
    return recordings.none()


def recording_list(*, game: str | None = None, subject: str | None = None):
    recordings = Recording.objects.select_related("subject", "rig")
    if game:
        recordings = recordings.filter(game=game)
    if subject:
        recordings = recordings.filter(subject__code=subject)
    return recordings


def recording_as_json(recording: Recording) -> dict:
    return {
        "id": recording.pk,
        "subject": recording.subject.code,
        "game": recording.game,
        "rig": recording.rig.name if recording.rig else None,
        "format": recording.file_format,
        "original_name": recording.original_name,
        "sha256": recording.sha256,
        "size_bytes": recording.size_bytes,
        "sfreq": recording.sfreq,
        "n_channels": recording.n_channels,
        "channels": recording.channel_names,
        "duration_s": round(recording.duration_s, 3),
        "n_markers": recording.n_markers,
        "error_fraction": round(recording.error_fraction, 4),
        "recorded_at": recording.recorded_at.isoformat() if recording.recorded_at else None,
        "uploaded_at": recording.uploaded_at.isoformat(),
        "url": f"/recordings/{recording.pk}/",
    }
