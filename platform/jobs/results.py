"""The shapes of finished jobs' results: the one place other apps learn what a result holds.

``Job.result`` is JSON; each kind's ``run`` / ``gather`` (:mod:`jobs.kinds`) returns one of
the shapes below, and the dashboards and the study comparison read results only through the
readers here (:func:`latest_result`, :func:`errp_figures`), so a change of shape is made in
the kind and here, and nowhere else.
"""

from __future__ import annotations

from typing import Any, NotRequired, TypedDict

from jobs.models import Job

COMPARED_SETTINGS_IGNORED = ("recordings", "seed")
"""Settings that do not make two decoder evaluations different rows of the manual-vs-ErrP
comparison (which sessions, the fold shuffle): the newest evaluation of a game, pace and
the other settings stands for the others."""


def compared_settings(settings: dict | None) -> dict:
    """A job's settings but :data:`COMPARED_SETTINGS_IGNORED`: what a comparison row stores
    to tell evaluations apart (:attr:`ErrpFigure.settings`)."""
    return {k: v for k, v in (settings or {}).items() if k not in COMPARED_SETTINGS_IGNORED}


class ErrpFigure(TypedDict):
    """The manual-vs-ErrP comparison row a decoding job stores (:func:`eeg.labelling.errp_figure`
    makes it)."""

    game: str
    source: str
    label: str
    n_subjects: int
    tpr_correct: float | None
    tpr_incorrect: float | None
    epoch_end_ms: float
    decode_ms: float | None
    latency_ms: float | None
    pace_s: NotRequired[float | None]
    """Time between the decoded sessions' actions (s); absent in results from before."""
    settings: NotRequired[dict[str, Any]]
    """The job's settings but its recordings and seed (:func:`compared_settings`)."""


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
    figures: NotRequired[dict[str, Any]]
    """Per game :func:`eeg.figures.decoder_figures` (ROC, confusion, waveform, AUC interval)."""
    settings: NotRequired[dict[str, Any]]
    """The validated settings the result was computed with (defaults filled in)."""


class ZeroShotResult(TypedDict):
    """Kind ``zeroshot``: :func:`eeg.evaluation.zero_shot` with the within-game diagonal."""

    recordings: list[LoadedRecording]
    within_game: dict[str, Any]
    zero_shot: dict[str, Any]
    grand_average: dict[str, Any]
    figures: NotRequired[dict[str, Any]]
    """As :class:`DecoderResult`'s."""
    settings: NotRequired[dict[str, Any]]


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


class NoSuchResult(LookupError):
    """A job asked for by id that is not a succeeded job of the kinds a page shows."""


def finished_jobs(*kinds: str, limit: int = 50) -> list[Job]:
    """Succeeded jobs of ``kinds``, newest first (a dashboard's job picker)."""
    return list(
        Job.objects.filter(kind__in=kinds, status=Job.Status.SUCCEEDED)
        .select_related("created_by")
        .order_by("-finished_at", "-id")[:limit]
    )


def chosen_result(kinds: tuple[str, ...], job_id: str | None) -> tuple[Job | None, dict | None]:
    """The result of job ``job_id`` (a query-string value) when given, else the newest of
    :func:`latest_result`. Raises :class:`NoSuchResult` naming the problem when ``job_id`` is
    not the id of a succeeded job of one of ``kinds``."""
    if not job_id:
        return latest_result(*kinds)
    if not str(job_id).isdigit():
        raise NoSuchResult(f"job must be a job id, got {str(job_id)[:40]!r}")
    job = Job.objects.filter(pk=int(job_id), kind__in=kinds).first()
    if job is None:
        raise NoSuchResult(f"no {' or '.join(kinds)} job {job_id}")
    if job.status != Job.Status.SUCCEEDED:
        raise NoSuchResult(f"job {job_id} has no result: it is {job.status}")
    return job, job.result


def latest_result(*kinds: str) -> tuple[Job | None, dict | None]:
    """:func:`latest_finished` and its result."""
    job = latest_finished(*kinds)
    return job, (job.result if job is not None else None)


def errp_figures(job: Job) -> list[ErrpFigure]:
    """The comparison rows a decoder or subjectivity job stored (none for other kinds)."""
    return list((job.result or {}).get("errp_figures", []))
