"""Reads of the jobs app."""

from __future__ import annotations

from jobs.models import Job


def job_get(*, job_id: int) -> Job | None:
    return Job.objects.filter(pk=job_id).first()


def job_list(*, kind: str | None = None, limit: int = 100):
    jobs = Job.objects.filter(parent__isnull=True).select_related("created_by")
    if kind:
        jobs = jobs.filter(kind=kind)
    return jobs[:limit]


def job_status_counts() -> dict[str, int]:
    from django.db.models import Count

    rows = Job.objects.values("status").annotate(n=Count("id"))
    return {row["status"]: row["n"] for row in rows}
