"""The job kinds: one :class:`JobKind` per kind, one module per kind, one registry.

To add a kind: write a module here with its ``validate`` and ``run`` (or ``plan`` and
``gather``) and a ``JobKind``, add it to :data:`KINDS` below and its value to ``Job.Kind``
(plus the migration ``makemigrations`` writes). The ``errp.E010`` system check fails while
the two disagree. Nothing else changes: the services, tasks and pages read the kind.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from jobs.kinds import decoding, demo_lab, diagnostic, reproduce, rl, subjectivity
from jobs.kinds.base import (
    FinishedPart,
    FollowUp,
    GatherContext,
    JobKind,
    Outcome,
    Part,
    ProgressFn,
    RunContext,
    SettingsError,
)
from jobs.kinds.fields import check_shape

__all__ = [
    "KINDS",
    "FinishedPart",
    "FollowUp",
    "GatherContext",
    "JobKind",
    "Outcome",
    "Part",
    "ProgressFn",
    "RunContext",
    "SettingsError",
    "get_kind",
    "registered",
    "validate_settings",
]

KINDS: dict[str, JobKind] = {
    kind.name: kind
    for kind in (
        diagnostic.KIND,
        demo_lab.KIND,
        decoding.DECODER,
        decoding.ZEROSHOT,
        subjectivity.KIND,
        rl.KIND,
        rl.PART,
        reproduce.KIND,
        reproduce.DECODING_PART,
    )
}
"""Every job kind by name."""


def get_kind(name: str) -> JobKind:
    """The kind called ``name``; :class:`SettingsError` naming the known ones otherwise."""
    kind = KINDS.get(name)
    if kind is None:
        raise SettingsError(f"unknown job kind {name!r}; expected one of {sorted(KINDS)}")
    return kind


def validate_settings(name: str, settings: dict) -> dict:
    """Clean settings of a job of kind ``name`` (raises :class:`SettingsError`)."""
    kind = get_kind(name)
    if not isinstance(settings, dict):
        raise SettingsError(f"settings must be a JSON object, got {type(settings).__name__}")
    check_shape(settings)  # no kind takes paths, deep nesting or endless lists
    return kind.validate(settings)


@contextmanager
def registered(kind: JobKind) -> Iterator[JobKind]:
    """``kind`` in the registry for the duration of a ``with`` block (tests, plug-ins)."""
    if kind.name in KINDS:
        raise ValueError(f"a job kind {kind.name!r} is registered already")
    KINDS[kind.name] = kind
    try:
        yield kind
    finally:
        del KINDS[kind.name]
