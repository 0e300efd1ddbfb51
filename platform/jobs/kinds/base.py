"""What a job kind is: one :class:`JobKind` object, and the plain values it deals in.

A kind either **runs** (``run(settings, context) -> dict | Outcome``) or **fans out** into
parts (``plan(settings) -> [Part]``, then ``gather(settings, parts, context) -> dict`` once
every part has finished). Kind modules never import ``jobs.services`` or ``jobs.tasks``: the
task hands a kind a :class:`RunContext` (progress callable, artifact folder), and a kind that
wants other jobs queued after it returns them as :class:`FollowUp` s in its :class:`Outcome`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from jobs.broker import DEFAULT_QUEUE, JOB_QUEUES


class SettingsError(ValueError):
    """Job settings that do not validate; the message names the field and the problem.

    ``field`` is the field's path (``settings.experiments[0].seeds``); left out, it is read
    from the start of the message, which names it.
    """

    def __init__(self, message: str, field: str = "") -> None:
        super().__init__(message)
        if not field:
            named = re.match(r"settings(?:\.\w+|\[\d+\])*", message)
            field = named.group(0) if named else "settings"
        self.field = field


class ProgressFn(Protocol):
    def __call__(self, fraction: float, message: str = "", log: str = "") -> None:
        """Report ``fraction`` (0..1) done; may raise ``JobCancelled`` when staff cancelled."""


@dataclass(frozen=True)
class RunContext:
    """What a running kind gets from the task that runs it."""

    job_id: int
    """The job's id (for provenance in the files it writes)."""
    progress: ProgressFn
    """``progress(fraction, message="", log="")``: stored (throttled) and sent to browsers."""
    artifact_dir: Path | None = None
    """A fresh folder; every file written here is stored with the job when it succeeds."""


@dataclass(frozen=True)
class FollowUp:
    """A job to queue once this one has succeeded (its id lands in ``result.queued_jobs``)."""

    kind: str
    settings: dict


@dataclass(frozen=True)
class Outcome:
    """What a run returns when it is more than a result."""

    result: dict
    follow_ups: Sequence[FollowUp] = ()

    @classmethod
    def of(cls, value: dict | Outcome) -> Outcome:
        return value if isinstance(value, Outcome) else cls(value)


@dataclass(frozen=True)
class Part:
    """One part of a fanned-out job: a child job of kind ``kind`` (a part kind)."""

    kind: str
    settings: dict


@dataclass(frozen=True)
class FinishedPart:
    """A part, as its parent's gather sees it."""

    kind: str
    result: dict
    worker: str
    """``host:pid`` of the process that ran it."""
    wall_s: float


@dataclass(frozen=True)
class GatherContext:
    """What a gather gets: the parent job's id and start, and its artifact folder."""

    job_id: int
    started_at: float
    """Epoch seconds when the parent started."""
    artifact_dir: Path


@dataclass(frozen=True)
class Setting:
    """One field of a kind's settings, as the start form describes it.

    The kind's ``validate`` is the rule; a test holds every ``Setting`` to it (its default is
    what ``validate`` fills in, its example passes).
    """

    name: str
    description: str
    default: Any = None
    """What ``validate`` uses when the field is left out (None: no default)."""
    example: Any = None
    """A value that works: shown in the form's example (a callable reads it from the stored
    data, e.g. recording ids; it returns None when there is nothing to show)."""
    nested: tuple[Setting, ...] = ()
    """The fields of each item, for a list of typed settings (``rl.settings.Settings``)."""

    def example_value(self) -> Any:
        value = self.example() if callable(self.example) else self.example
        return self.default if value is None else value


def example_settings(settings: tuple[Setting, ...]) -> dict:
    """The settings a kind's form starts from: each field's example (or default)."""
    example = {}
    for setting in settings:
        value = setting.example_value()
        if value is not None:
            example[setting.name] = value
    return example


@dataclass(frozen=True)
class JobKind:
    """Everything the platform needs to know about one kind of job.

    Give either ``run`` or both ``plan`` and ``gather``.
    """

    name: str
    """The ``Job.Kind`` value (at most 20 characters)."""
    validate: Callable[[dict], dict]
    """Settings as given -> clean settings (stored); raises :class:`SettingsError`."""
    run: Callable[[dict, RunContext], dict | Outcome] | None = None
    """Do the work; JSON-able result (or an :class:`Outcome` with follow-ups)."""
    plan: Callable[[dict], list[Part]] | None = None
    """The parts a fanned-out job splits into (computed once, when it starts)."""
    gather: Callable[[dict, list[FinishedPart], GatherContext], dict] | None = None
    """The fanned-out job's result from its finished parts."""
    queue: str = DEFAULT_QUEUE
    """The broker queue its tasks go to (``jobs.broker.JOB_QUEUES``)."""
    is_part: bool = False
    """Created by a parent's ``plan`` only: not offered on the start form."""
    on_sessions: bool = False
    """The sessions page starts it on the sessions ticked there (``{"recordings": [...]}``)."""
    rig_files: tuple[str, ...] = ()
    """Suffixes of its files a rig token may download (files of its own rig's sessions)."""
    settings: tuple[Setting, ...] = ()
    """Its settings described for the start form (:class:`Setting`); a test holds them to
    ``validate``."""

    def __post_init__(self) -> None:
        if len(self.name) > 20:
            raise ValueError(f"job kind name {self.name!r} is longer than 20 characters")
        if self.queue not in JOB_QUEUES:
            raise ValueError(f"job kind {self.name!r}: queue {self.queue!r} not in {JOB_QUEUES}")
        fans_out = self.plan is not None or self.gather is not None
        if fans_out == (self.run is not None) or (fans_out and None in (self.plan, self.gather)):
            raise ValueError(f"job kind {self.name!r}: give run, or plan and gather")

    @property
    def fans_out(self) -> bool:
        return self.plan is not None

    def example(self) -> dict:
        """Settings that work, for the start form (from the stored data where they must)."""
        return example_settings(self.settings)
