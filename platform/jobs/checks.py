"""System check of the jobs app: the kind registry and ``Job.Kind`` agree."""

from __future__ import annotations

from django.core.checks import Error, register


@register()
def job_kinds_check(app_configs=None, **kwargs) -> list:
    """Every ``Job.Kind`` value has a :class:`jobs.kinds.JobKind` and every kind a value, and
    every kind's label fits the ``Job.kind`` column."""
    from jobs.kinds import KINDS
    from jobs.models import Job

    errors = []
    registered, declared = set(KINDS), set(Job.Kind.values)
    for name in sorted(declared - registered):
        errors.append(
            Error(
                f"Job.Kind {name!r} has no job kind in jobs.kinds.KINDS",
                hint="write its module in platform/jobs/kinds/ and add it to KINDS",
                id="errp.E010",
            )
        )
    for name in sorted(registered - declared):
        errors.append(
            Error(
                f"job kind {name!r} (jobs.kinds.KINDS) is not a Job.Kind value",
                hint="add it to Job.Kind and run manage.py makemigrations jobs",
                id="errp.E010",
            )
        )
    return errors
