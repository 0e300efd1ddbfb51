"""Stored recordings as the EEG package's sessions: what the decoding kinds analyse."""

from __future__ import annotations

from jobs.kinds.base import ProgressFn, SettingsError


def load_sessions(
    ids: list[int],
    progress: ProgressFn,
    share: float,
    *,
    preprocessing=None,
    channels: list[str] | None = None,
) -> tuple[dict, list[dict]]:
    """``sessions[subject][task] -> EpochSet`` of the stored recordings ``ids``, and a
    description of what was loaded.

    ``task`` is the recording's game (ErrP Lab's sap/v1 markers) or the dataset's own task
    (a recording whose events are mapped, ``Recording.event_mapping``): several recordings
    of one subject and task are pooled; zero-shot transfer runs between tasks.
    ``preprocessing`` (:class:`eeg.preprocessing.PreprocessingSettings`, default the
    paper's) and ``channels`` (default every EEG channel) are the job's decoder settings.

    Progress goes from 0 to ``share`` as the recordings are read.
    """
    import mne

    from core import media
    from eeg.events import EventMapping
    from eeg.io.base import RecordingError
    from eeg.preprocessing import (
        EpochSetMismatch,
        PreprocessingError,
        epochs_from_events,
        epochs_from_raw,
        pool_epoch_sets,
    )
    from eeg.simulate import is_simulated
    from recordings.selectors import recordings_by_subject_and_task

    sessions: dict = {}
    loaded = []
    recordings = recordings_by_subject_and_task(ids)
    picks = list(channels) if channels else "eeg"
    for index, recording in enumerate(recordings, 1):
        with media.local_copy(recording.normalised.name) as path:  # a download on S3
            raw = mne.io.read_raw_fif(path, preload=True, verbose="error")
        try:
            if recording.event_mapping:
                epochs = epochs_from_events(
                    raw, EventMapping.from_dict(recording.event_mapping), preprocessing,
                    picks=picks, task=recording.task_name,
                    source=f"recording {recording.pk}",
                )  # fmt: skip
            else:
                epochs = epochs_from_raw(raw, preprocessing, picks=picks)
        except (RecordingError, PreprocessingError) as error:
            problem = getattr(error, "problem", None) or str(error)
            raise SettingsError(
                f"recording {recording.pk} ({recording.original_name}): {problem}"
            ) from None
        subject, task = recording.subject.code, recording.task_name
        n_epochs = len(epochs.y)  # this recording's, before it joins the subject's others
        previous = sessions.setdefault(subject, {}).get(task)
        try:
            sessions[subject][task] = pool_epoch_sets(
                [*([previous] if previous is not None else []), epochs]
            )
        except EpochSetMismatch:
            raise SettingsError(
                f"recordings of {subject}/{task} differ in channels, sampling rate or epoch "
                "window; decode them separately"
            ) from None
        loaded.append(
            {
                "recording": recording.pk,
                "subject": subject,
                "game": task,
                "task": task,
                "epochs": n_epochs,
                "description": raw.info.get("description") or "",
                # provenance as data: set at upload from the file or the uploader, so an
                # EDF or BrainVision copy of a simulated session counts as simulated too
                "simulated": bool(recording.simulated) or is_simulated(raw.info.get("description")),
            }
        )
        progress(share * index / len(recordings), f"loaded recording {index}/{len(recordings)}")
    return sessions, loaded


def progress_between(progress: ProgressFn, start: float, end: float, what: str):
    """An ``on_step(done, total, label)`` for :mod:`eeg.evaluation` that reports from
    ``start`` to ``end`` of the job as "<what> <done>/<total> (<label>)": one report per
    fold or subject-game, each a cancel check (the progress callable raises when the job
    must stop)."""

    def on_step(done: int, total: int, label: str) -> None:
        fraction = start + (end - start) * done / max(total, 1)
        progress(fraction, f"{what} {done}/{total} ({label})")

    return on_step


def example_recordings(*, kind: str) -> list[int] | None:
    """Ids of stored recordings a start-form example can use (None when there are none):

    - ``"one_subject"``: every game of the subject with the most games (a decoder, a
      zero-shot matrix: train on one game, test on the others);
    - ``"one_game"``: up to 12 subjects' sessions of the game most subjects played (the
      subjectivity analyses compare subjects on one game; they need two at least).
    """
    from collections import defaultdict

    from recordings.selectors import recording_subjects_and_tasks

    if kind == "one_subject":  # the games and tasks of one subject
        rows = recording_subjects_and_tasks()
        by_subject: dict = defaultdict(dict)
        for pk, subject, game, task in rows:
            by_subject[subject].setdefault(game or task or "custom", pk)
        if not by_subject:
            return None
        best = max(by_subject.values(), key=len)
        return sorted(best.values())
    # the subjectivity analyses read the games' SAPs: ErrP Lab's recordings only
    rows = recording_subjects_and_tasks(games_only=True)
    by_game: dict = defaultdict(dict)
    for pk, subject, game, _task in rows:
        by_game[game].setdefault(subject, pk)
    if not by_game:
        return None
    subjects = max(by_game.values(), key=len)
    if len(subjects) < 2:
        return None
    return sorted(list(subjects.values())[:12])
