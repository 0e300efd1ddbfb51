"""Reads of the jobs app."""

from __future__ import annotations

from dataclasses import dataclass

from core.api_edge import hash_token
from jobs.models import ApiToken, Job

JobKind = Job.Kind
"""The kinds of job (``Job.Kind``, a ``TextChoices``: each member is the kind's name, a
``str``): another app names a kind with it (``JobKind.DECODER``) rather than importing the
jobs app's models. ``Job`` itself is importable from here as the type the reads below
return, for annotations."""


def job_get(*, job_id: int) -> Job | None:
    return Job.objects.filter(pk=job_id).first()


@dataclass(frozen=True)
class JobFilters:
    """What the jobs list is narrowed to (each empty: any). Built from a query string by
    :meth:`from_query`, which ignores values that are not choices (a hand-edited URL shows
    every job rather than an error page)."""

    kind: str = ""
    status: str = ""
    by: str = ""
    """Username of whoever started the job."""

    @classmethod
    def from_query(cls, query) -> JobFilters:
        kind = query.get("kind", "")
        status = query.get("status", "")
        return cls(
            kind=kind if kind in Job.Kind.values else "",
            status=status if status in Job.Status.values else "",
            by=str(query.get("by", ""))[:150],
        )

    @property
    def active(self) -> bool:
        return bool(self.kind or self.status or self.by)


def job_list(*, kind: str | None = None, filters: JobFilters | None = None, limit: int = 100):
    """Top-level jobs (parts are shown on their parent's page), newest first."""
    jobs = Job.objects.filter(parent__isnull=True).select_related("created_by")
    filters = filters or JobFilters(kind=kind or "")
    if filters.kind:
        jobs = jobs.filter(kind=filters.kind)
    if filters.status:
        jobs = jobs.filter(status=filters.status)
    if filters.by:
        jobs = jobs.filter(created_by__username=filters.by)
    return jobs[:limit]


def is_active_staff_api_token(*, token: str) -> bool:
    """Whether ``token`` is an active jobs-API token of an active staff user.

    Reads only (unlike :func:`jobs.services.api_token_user`, it records no use): the
    request-body check (:mod:`core.body_limits`) asks it before a byte of the body is read.

    Parameters
    ----------
    token : str
        The token as presented, in clear text.

    Returns
    -------
    bool
        True when an active token's stored hash is the token's and its user is active and
        staff; one ``EXISTS`` query.
    """
    return ApiToken.objects.filter(
        token_hash=hash_token(token), active=True, user__is_active=True, user__is_staff=True
    ).exists()


def job_starters() -> list[str]:
    """Usernames that started a top-level job (the jobs list's "by" filter)."""
    return list(
        Job.objects.filter(parent__isnull=True, created_by__isnull=False)
        .values_list("created_by__username", flat=True)
        .distinct()
        .order_by("created_by__username")
    )


def rerun_settings(job: Job) -> dict:
    """The settings to start ``job`` again with: what was given, without what validation
    added (a reproduction's expanded plan), so the form shows what a person would type."""
    from jobs.kinds import KINDS

    kind = KINDS.get(job.kind)
    if kind is None or not kind.settings:
        return dict(job.settings)
    documented = {s.name for s in kind.settings}
    return {k: v for k, v in job.settings.items() if k in documented}


def comparison_key(figure: dict) -> tuple:
    """What tells manual-vs-ErrP rows apart: game, pace, source and the decoding settings
    (but :data:`jobs.results.COMPARED_SETTINGS_IGNORED`)."""
    import json

    from jobs.results import compared_settings

    return (
        figure.get("game"),
        figure.get("pace_s"),
        figure.get("source"),
        json.dumps(compared_settings(figure.get("settings")), sort_keys=True),
    )


def newest_per_setting(figures: list[dict]) -> list[dict]:
    """The first (newest, when ``figures`` are newest first) of each :func:`comparison_key`:
    not every decoder job ever run adds a row."""
    seen, kept = set(), []
    for figure in figures:
        key = comparison_key(figure)
        if key not in seen:
            seen.add(key)
            kept.append(figure)
    return kept


def decoding_evaluations(*, game: str, scan: int = 20) -> list[tuple[Job, dict]]:
    """The ErrP decoding evaluations of ``game`` that finished decoder and subjectivity jobs
    stored (``result["errp_figures"]``, rows of :func:`eeg.labelling.errp_figure`), each
    with its job: of the ``scan`` newest such jobs, newest first, the newest only of each
    game, pace and settings (:func:`comparison_key`). Read by the studies' comparison
    page."""
    from jobs.results import errp_figures

    jobs = Job.objects.filter(
        kind__in=[Job.Kind.DECODER, Job.Kind.SUBJECTIVITY], status=Job.Status.SUCCEEDED
    ).order_by("-finished_at", "-id")[:scan]
    found, seen = [], set()
    for job in jobs:
        for figure in errp_figures(job):
            if figure.get("game") != game or comparison_key(figure) in seen:
                continue
            seen.add(comparison_key(figure))
            found.append((job, figure))
    return found
