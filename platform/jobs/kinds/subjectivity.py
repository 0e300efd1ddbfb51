"""Kind ``subjectivity``: :func:`eeg.evaluation.evaluate_subjectivity` on stored sessions of
one game.

Settings: ``{"recordings": [ids...], "n_splits": 10, "seed": 0}`` (sessions of one game, at
least two subjects; several sessions of a subject are pooled). The result holds the four
analyses of the paper's "dependence and subjectivity of errors" section as returned by the
EEG package, plus what the dashboard draws that the analyses do not return:

- ``trials``: per state of the game (Maze: ``(row, col)``), how many actions were shown,
  how many of them were wrong (oracle) and how many were decoded as errors (the out-of-fold
  predictions of the same k-fold CV within each subject);
- ``per_subject_decoded``: per subject the decoded TPR on correct and wrong moves;
- ``errp_figures``: the row the manual-vs-ErrP comparison shows (see :mod:`eeg.labelling`).

The kind checks the settings, loads the sessions and stores what the EEG package returns.
"""

from __future__ import annotations

from jobs.kinds.base import JobKind, RunContext, Setting, SettingsError
from jobs.kinds.fields import int_field, recording_ids, reject_unknown
from jobs.kinds.sessions import example_recordings, load_sessions, progress_between
from jobs.results import SubjectivityResult


def validate(settings: dict) -> dict:
    from recordings.selectors import dataset_task_recordings, recording_games_and_subjects

    reject_unknown(settings, {"recordings", "n_splits", "seed"})
    ids = recording_ids(settings)
    rows = recording_games_and_subjects(ids)
    tasks = sorted(f"{pk} ({task or 'unnamed task'})" for pk, task in dataset_task_recordings(ids))
    if tasks:
        # The analyses are per state of a game's agent (its grid, its actions); a dataset's
        # own events carry no state, so its sessions cannot be read here.
        raise SettingsError(
            "settings.recordings: the subjectivity analyses need sessions of ErrP Lab's "
            f"games (their states); of a dataset's own task: {', '.join(tasks)}"
        )
    games = sorted({game for game, _ in rows})
    if len(games) != 1:
        raise SettingsError(
            "settings.recordings: the subjectivity analyses compare subjects on one game; "
            f"these sessions are of {', '.join(games)}"
        )
    subjects = {code for _, code in rows}
    if len(subjects) < 2:
        raise SettingsError(
            "settings.recordings: the subjectivity analyses need sessions of at least two "
            f"subjects, got {len(subjects)}"
        )
    return {
        "recordings": ids,
        "n_splits": int_field(settings, "n_splits", 10, 2, 20),
        "seed": int_field(settings, "seed", 0, 0, 2**31 - 1),
    }


def run(settings: dict, context: RunContext) -> SubjectivityResult:
    from eeg.evaluation import evaluate_subjectivity

    progress = context.progress
    sessions, loaded = load_sessions(settings["recordings"], progress, 0.2)
    game = loaded[0]["game"]

    evaluation = evaluate_subjectivity(
        {subject: games[game] for subject, games in sessions.items()}, game=game,
        n_splits=settings["n_splits"], seed=settings["seed"], recordings=loaded,
        evaluation="subjectivity job",
        on_step=progress_between(progress, 0.2, 0.85, "subjectivity analyses: fold"),
        on_model=progress_between(progress, 0.85, 0.98, "decoding time: subject"),
    )  # fmt: skip
    return {"game": game, "recordings": loaded, **evaluation}


SETTINGS = (
    Setting(
        "recordings",
        "ids of stored sessions of ONE game, of two subjects or more (required)",
        example=lambda: example_recordings(kind="one_game"),
    ),
    Setting("n_splits", "folds of the per-subject cross-validation (2-20)", default=10),
    Setting("seed", "seed of the fold split", default=0),
)
KIND = JobKind("subjectivity", validate, run, on_sessions=True, settings=SETTINGS)
