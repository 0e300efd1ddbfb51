"""The shapes of finished jobs' results: the one place other apps learn what a result holds.

``Job.result`` is JSON; each kind's ``run`` / ``gather`` (:mod:`jobs.kinds`) returns one of
the shapes below, and the dashboards and the study comparison read results only through the
readers here (:func:`latest_result`, :func:`errp_figures`), so a change of shape is made in
the kind and here, and nowhere else.
"""

from __future__ import annotations

from typing import Any, TypedDict

from jobs.models import Job


class ErrpFigure(TypedDict):
    """The manual-vs-ErrP comparison row a decoding job stores (:mod:`jobs.decoded`)."""

    game: str
    source: str
    label: str
    n_subjects: int
    tpr_correct: float | None
    tpr_incorrect: float | None
    epoch_end_ms: float
    decode_ms: float | None
    latency_ms: float | None


class LoadedRecording(TypedDict):
    recording: int
    subject: str
    game: str
    epochs: int
    description: str
    simulated: bool


class DecoderResult(TypedDict):
    """Kind ``decoder``: within-game CV (:func:`eeg.evaluation.within_game`), model files."""

    recordings: list[LoadedRecording]
    within_game: dict[str, Any]
    models: list[str]
    errp_figures: list[ErrpFigure]


class ZeroShotResult(TypedDict):
    """Kind ``zeroshot``: :func:`eeg.evaluation.zero_shot` with the within-game diagonal."""

    recordings: list[LoadedRecording]
    within_game: dict[str, Any]
    zero_shot: dict[str, Any]
    grand_average: dict[str, Any]


class SubjectivityResult(TypedDict):
    """Kind ``subjectivity``: :func:`eeg.evaluation.subjectivity` and what the page draws."""

    game: str
    recordings: list[LoadedRecording]
    n_splits: int
    grid_shape: list[int] | None
    analyses: dict[str, Any]
    per_subject_decoded: dict[str, dict[str, Any]]
    trials: list[dict[str, Any]]
    errp_figures: list[ErrpFigure]


class RlExperiment(TypedDict):
    settings: dict[str, Any]
    summary: dict[str, Any]
    """:meth:`rl.result.Result.summary`."""
    success_rate_mean: list[float]
    success_rate_std: list[float]
    complete_episodes: list[int | None]
    queries: list[int]


class RlResult(TypedDict):
    """Kind ``rl``: one entry per experiment."""

    experiments: list[RlExperiment]


ReproductionResult = dict[str, Any]
"""Kind ``reproduce``: the ``results.json`` of :func:`rl.report.write_report` (its schema is
documented there and in ``rl/README.md``)."""


def latest_finished(*kinds: str) -> Job | None:
    """The newest succeeded job of the first of ``kinds`` that has one."""
    for kind in kinds:
        job = (
            Job.objects.filter(kind=kind, status=Job.Status.SUCCEEDED)
            .order_by("-finished_at", "-id")
            .first()
        )
        if job is not None:
            return job
    return None


def latest_result(*kinds: str) -> tuple[Job | None, dict | None]:
    """:func:`latest_finished` and its result."""
    job = latest_finished(*kinds)
    return job, (job.result if job is not None else None)


def errp_figures(job: Job) -> list[ErrpFigure]:
    """The comparison rows a decoder or subjectivity job stored (none for other kinds)."""
    return list((job.result or {}).get("errp_figures", []))
