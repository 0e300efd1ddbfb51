"""Kind ``subjectivity``: :func:`eeg.evaluation.subjectivity` on stored sessions of one game.

Settings: ``{"recordings": [ids...], "n_splits": 10, "seed": 0}`` (sessions of one game, at
least two subjects; several sessions of a subject are pooled). The result holds the four
analyses of the paper's "dependence and subjectivity of errors" section as returned by the
EEG package, plus what the dashboard draws that the analyses do not return:

- ``trials``: per state of the game (Maze: ``(row, col)``), how many actions were shown,
  how many of them were wrong (oracle) and how many were decoded as errors (the out-of-fold
  predictions of the same k-fold CV within each subject);
- ``per_subject_decoded``: per subject the decoded TPR on correct and wrong moves;
- ``errp_figures``: the row the manual-vs-ErrP comparison shows (see :mod:`jobs.decoded`).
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


def _grid_shape(game: str) -> tuple[int, int] | None:
    if game != "maze":
        return None
    from games.maze import LAYOUT

    return (len(LAYOUT), len(LAYOUT[0]))


def run(settings: dict, context: RunContext) -> SubjectivityResult:
    import numpy as np

    from eeg.decoding import ErrPDecoder
    from eeg.evaluation import cross_validate, subjectivity
    from jobs.decoded import decode_time_ms, errp_figure, session_source

    progress = context.progress
    sessions, loaded = load_sessions(settings["recordings"], progress, 0.2)
    game = loaded[0]["game"]
    per_subject = {subject: games[game] for subject, games in sessions.items()}
    n_splits, seed = settings["n_splits"], settings["seed"]
    grid = _grid_shape(game)

    analyses = subjectivity(
        per_subject, n_splits=n_splits, seed=seed, grid_shape=grid,
        on_step=progress_between(progress, 0.2, 0.6, "subjectivity analyses: fold"),
    )  # fmt: skip

    # The same CV again, for the per-trial decoded labels the analyses do not return.
    states: dict[tuple, dict] = {}
    decoded, rates, decode_ms = {}, [], []
    subjects = sorted(per_subject.items())
    for index, (subject, epochs) in enumerate(subjects):
        known = epochs.y >= 0
        X, y = epochs.X[known], epochs.y[known]
        saps = [s for s, k in zip(epochs.saps, known, strict=True) if k]
        start = 0.6 + 0.35 * index / len(subjects)
        cv = cross_validate(
            X, y, n_splits=n_splits, seed=seed,
            on_step=progress_between(
                progress, start, start + 0.35 / len(subjects),
                f"decoded labels: subject {index + 1}/{len(subjects)}, fold",
            ),
        )  # fmt: skip
        predicted = np.asarray(cv["predicted"])
        tpr_correct = float((predicted[y == 0] == 0).mean()) if (y == 0).any() else None
        tpr_incorrect = float((predicted[y == 1] == 1).mean()) if (y == 1).any() else None
        decoded[subject] = {
            "tpr_correct": tpr_correct,
            "tpr_incorrect": tpr_incorrect,
            "n_correct": int((y == 0).sum()),
            "n_wrong": int((y == 1).sum()),
            "auc": cv["auc"],
        }
        rates.append((tpr_correct, tpr_incorrect))
        for sap, label, guess in zip(saps, y, predicted, strict=True):
            cell = states.setdefault(
                tuple(int(v) for v in sap.state),
                {"actions": 0, "wrong": 0, "decoded_error": 0, "commission": 0, "omission": 0},
            )
            cell["actions"] += 1
            cell["wrong"] += int(label == 1)
            cell["decoded_error"] += int(guess == 1)
            if sap.outcome in ("commission", "omission"):
                cell[sap.outcome] += 1
        decode_ms.append(decode_time_ms(ErrPDecoder().fit(X, y), X))

    source = session_source(loaded)
    figure = errp_figure(
        game=game,
        label=f"subjectivity job, {n_splits}-fold CV, {len(per_subject)} subjects ({source})",
        source=source,
        per_subject_rates=rates,
        epoch_end_s=float(next(iter(per_subject.values())).times[-1]),
        decode_ms=decode_ms,
    )
    return {
        "game": game,
        "recordings": loaded,
        "n_splits": n_splits,
        "grid_shape": list(grid) if grid else None,
        "analyses": analyses,
        "per_subject_decoded": decoded,
        "trials": [{"state": list(state), **counts} for state, counts in sorted(states.items())],
        "errp_figures": [figure],
    }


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
