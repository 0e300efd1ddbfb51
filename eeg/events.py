"""Events of any dataset: which of a recording's own events are errors and which are correct.

ErrP Lab's own recordings carry one ``sap/v1`` marker per action (:mod:`eeg.markers`), whose
oracle outcome is the label. A recording from elsewhere carries its own events: BrainVision
markers (MNE names them ``Stimulus/S 96``, ``Response/R  1``, ``Comment/target``), EDF+/BDF+
annotations (``target``, ``96``), FIF annotations, or numeric triggers on a stim channel
(BioSemi's ``Status``, a FIF ``STI 014``). Such a recording can be decoded once the user says
which events are errors and which are correct: an :class:`EventMapping`.

The events of a file
--------------------
:func:`file_events` lists a recording's events: every annotation (its description, as the
reader gives it; ``BAD_...`` and ``EDGE ...`` spans and ``New Segment/`` are not events and
are left out), then every event on each stim channel (:func:`mne.find_events`,
described by its integer code, e.g. ``"96"``; on BioSemi's ``Status`` channel the low 16 bits,
the trigger bits). :func:`event_counts` counts them per
description, which is what ``errp decode events FILE`` prints so a user can choose.

Matching a pattern to an event (documented rules, in this order of care)
------------------------------------------------------------------------
A pattern is compared with each of an event's *names*:

1. the description exactly as the file has it (``Stimulus/S 96``, ``target``, ``96``);
2. for a BrainVision description ``<Type>/<name>``, the name without the type
   (``S 96``), whitespace runs collapsed (MNE pads codes: ``Stimulus/S  6`` is ``S 6``);
3. a bare number: for a numeric description (``96``, ``096``) and for a BrainVision
   *stimulus* ``Stimulus/S 96`` only -- never ``Response/R 96``: a response of the same
   number is another event, and must be named ``R 96`` (or in full).

A pattern with ``*``, ``?`` or ``[...]`` is a glob (:func:`fnmatch.fnmatchcase`, case
sensitive) tried on those names; a number pattern matches a number name of the same value
(``"96"`` matches ``"096"``); any other pattern must equal a name. Matching is case
sensitive everywhere.

Validation (every problem names the event)
------------------------------------------
- a pattern that matches no event of the file: a :class:`~eeg.io.base.RecordingError`
  that names the pattern and lists the file's events with counts;
- an event matched by a pattern of each class (overlapping classes): an error naming the
  event and both patterns;
- a class with no epochs (its events all lie too near the start or end of the data for
  the epoch window, or the file has none): an error naming the class and its patterns
  (raised by :func:`eeg.preprocessing.epochs_from_events`).

Such epochs belong to a named *task* (``"oddball"``, ``"cursor"``), not to one of the
three games: :func:`task_from_filename` guesses it from a BIDS-style name
(``sub-01_task-oddball_eeg.fif`` -> ``"oddball"``), else ``"custom"``.
"""

from __future__ import annotations

import fnmatch
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "Event",
    "EventMapping",
    "event_counts",
    "event_names",
    "file_events",
    "format_event_counts",
    "task_from_filename",
]

_GLOB = re.compile(r"[*?\[]")
_NUMBER = re.compile(r"^[+-]?\d+$")
_BV = re.compile(r"^([A-Za-z][A-Za-z ]*)/(.*)$")
_BV_STIMULUS_CODE = re.compile(r"^S\s*(\d+)$")
_TASK_RE = re.compile(r"(?:^|_)task-([A-Za-z0-9]+)")
_NOT_EVENTS = ("BAD", "EDGE")
TASK_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
"""A task name: letters, digits, ``_ . -``, at most 64 characters, not starting with a sign."""


@dataclass(frozen=True)
class Event:
    """One labelled event of a recording (one epoch of a task that is not a game).

    Attributes
    ----------
    onset : float
        Seconds from the first sample of the recording.
    description : str
        The event as the file has it (``"Stimulus/S 96"``, ``"target"``, ``"96"``).
    label : int
        1 = error (matched by the mapping's error patterns), 0 = correct.
    """

    onset: float
    description: str
    label: int


def task_from_filename(path: str | Path | None) -> str:
    """The ``task-<label>`` of a BIDS-style file name, else ``"custom"``."""
    if path is None:
        return "custom"
    m = _TASK_RE.search(Path(str(path)).name)
    return m.group(1) if m else "custom"


def check_task(task: str) -> str:
    """Return ``task`` if it is a valid task name, else raise ValueError naming it."""
    if not isinstance(task, str) or not TASK_RE.match(task):
        raise ValueError(
            f"task name {task!r} must be 1-64 letters, digits, '_', '.' or '-' "
            "(starting with a letter or digit)"
        )
    return task


def file_events(raw) -> list[tuple[float, str]]:
    """The events of a recording, in time order.

    Parameters
    ----------
    raw : mne.io.BaseRaw

    Returns
    -------
    events : list of (float, str)
        ``(onset, description)``: onset in seconds from the first sample; annotations as
        the reader names them (``BAD_...``/``EDGE ...`` spans and BrainVision's
        ``New Segment/`` left out), then stim-channel events as their integer code.
    """
    import mne

    out: list[tuple[float, str]] = []
    ann = raw.annotations
    onsets = np.asarray(ann.onset, dtype=float) - raw.first_time
    for onset, desc in zip(onsets, ann.description, strict=True):
        text = str(desc)
        if text.upper().startswith(_NOT_EVENTS) or text.startswith("New Segment/"):
            continue
        out.append((float(onset), text))
    stim = mne.pick_types(raw.info, stim=True, eeg=False, exclude=[])
    if len(stim):
        sfreq = float(raw.info["sfreq"])
        for pick in stim:
            name = raw.ch_names[pick]
            # BioSemi's Status: triggers are the low 16 bits, the bits above are the
            # amplifier's own (CMS in range, battery, ...)
            mask = {"mask": 0xFFFF, "mask_type": "and"} if name == "Status" else {}
            found = mne.find_events(
                raw,
                stim_channel=name,
                shortest_event=1,
                consecutive=True,
                initial_event=True,
                verbose="error",
                **mask,
            )
            for sample, _, code in found:
                out.append(((int(sample) - raw.first_samp) / sfreq, str(int(code))))
    out.sort(key=lambda e: e[0])
    return out


def event_counts(raw) -> dict[str, int]:
    """Number of events per description (``sap/v1`` markers grouped per game and outcome:
    ``"sap/v1 game=maze o=correct"``), most frequent first."""
    return _grouped_counts(desc for _, desc in file_events(raw))


def _grouped_counts(descriptions) -> dict[str, int]:
    from eeg.markers import is_sap_marker

    counts: Counter[str] = Counter()
    for desc in descriptions:
        if is_sap_marker(desc):
            fields = dict(kv.split("=", 1) for kv in desc.split()[1:] if "=" in kv)
            desc = f"sap/v1 game={fields.get('game', '?')} o={fields.get('o', '?')}"
        counts[desc] += 1
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def format_event_counts(counts: dict[str, int], limit: int = 40) -> str:
    """``'target' x 60, 'standard' x 240`` (at most ``limit`` kinds, then how many more)."""
    if not counts:
        return "(no events)"
    items = [f"{name!r} x {n}" for name, n in list(counts.items())[:limit]]
    if len(counts) > limit:
        items.append(f"... {len(counts) - limit} more kinds")
    return ", ".join(items)


def event_names(description: str) -> tuple[list[str], list[int]]:
    """The names a pattern is compared with (see the module docstring).

    Returns
    -------
    texts : list of str
        The description, and for ``<Type>/<name>`` the name (whitespace collapsed).
    numbers : list of int
        The description's number, for a numeric description or a BrainVision stimulus.
    """
    texts = [description]
    numbers: list[int] = []
    stripped = description.strip()
    if _NUMBER.match(stripped):
        numbers.append(int(stripped))
    m = _BV.match(description)
    if m:
        kind, name = m.group(1), " ".join(m.group(2).split())
        if name and name not in texts:
            texts.append(name)
        code = _BV_STIMULUS_CODE.match(name)
        if kind == "Stimulus" and code:
            numbers.append(int(code.group(1)))
    for n in numbers:
        if str(n) not in texts:
            texts.append(str(n))
    return texts, numbers


def _matches(pattern: str, description: str) -> bool:
    texts, numbers = event_names(description)
    if _GLOB.search(pattern):
        return any(fnmatch.fnmatchcase(t, pattern) for t in texts)
    if _NUMBER.match(pattern.strip()):
        if int(pattern.strip()) in numbers:
            return True
        return pattern == description
    return pattern in texts


def _split_codes(text: str, option: str) -> tuple[str, ...]:
    if not isinstance(text, str):
        raise ValueError(f"{option}: expected comma-separated event codes, got {text!r}")
    codes = tuple(c.strip() for c in text.split(",") if c.strip())
    if not codes:
        raise ValueError(f"{option}: no event code given")
    return codes


@dataclass(frozen=True)
class EventMapping:
    """Which events of a recording are errors (label 1) and which are correct (label 0).

    Parameters
    ----------
    error, correct : tuple of str
        Patterns (see the module docstring for how they match an event's description):
        exact descriptions, numbers, or ``*`` globs. Each class needs at least one.

    Examples
    --------
    >>> EventMapping.parse("Stimulus/S 96", "S 1*")  # doctest: +SKIP
    >>> EventMapping(error=("target",), correct=("standard",))  # doctest: +SKIP
    """

    error: tuple[str, ...]
    correct: tuple[str, ...]

    def __post_init__(self) -> None:
        for name in ("error", "correct"):
            value = getattr(self, name)
            if isinstance(value, str):
                value = (value,)
            value = tuple(value)
            if not value:
                raise ValueError(f"EventMapping.{name}: at least one event code is needed")
            for p in value:
                if not isinstance(p, str) or not p.strip():
                    raise ValueError(f"EventMapping.{name}: empty or non-text code {p!r}")
            object.__setattr__(self, name, tuple(p.strip() for p in value))
        same = sorted(set(self.error) & set(self.correct))
        if same:
            raise ValueError(
                f"event code {same[0]!r} is given both as an error and as a correct event"
            )

    @classmethod
    def parse(cls, error: str, correct: str) -> EventMapping:
        """From the command line's comma-separated lists (``--error-events``,
        ``--correct-events``); errors name the option."""
        return cls(
            error=_split_codes(error, "--error-events"),
            correct=_split_codes(correct, "--correct-events"),
        )

    def to_dict(self) -> dict:
        return {"error": list(self.error), "correct": list(self.correct)}

    @classmethod
    def from_dict(cls, data: dict) -> EventMapping:
        if not isinstance(data, dict) or set(data) != {"error", "correct"}:
            raise ValueError(
                f"an event mapping is {{'error': [...], 'correct': [...]}}, got {data!r}"
            )
        return cls(error=tuple(data["error"]), correct=tuple(data["correct"]))

    def label_of(self, description: str) -> int | None:
        """1, 0, or None (neither); raises ValueError when both classes match."""
        err = [p for p in self.error if _matches(p, description)]
        cor = [p for p in self.correct if _matches(p, description)]
        if err and cor:
            raise ValueError(
                f"event {description!r} matches error code {err[0]!r} and correct code "
                f"{cor[0]!r}: the classes overlap"
            )
        return 1 if err else 0 if cor else None

    def label_events(self, events, *, path: str | Path | None = None) -> list[Event]:
        """Label a recording's events.

        Parameters
        ----------
        events : list of (float, str)
            :func:`file_events` of the recording.
        path : str or None
            The file, named in errors.

        Returns
        -------
        labelled : list of Event
            The events either class matches, in time order.

        Raises
        ------
        RecordingError
            A pattern matches no event (the message lists the file's events with counts),
            or an event is matched by both classes.
        """
        from eeg.io.base import RecordingError

        counts = Counter(desc for _, desc in events)
        for cls_name, patterns in (("error", self.error), ("correct", self.correct)):
            for p in patterns:
                if not any(_matches(p, d) for d in counts):
                    listing = format_event_counts(_grouped_counts(d for _, d in events))
                    raise RecordingError(
                        path,
                        f"{cls_name} event {p!r} matches no event of the file; its events: "
                        f"{listing}",
                    )
        labels: dict[str, int | None] = {}
        for desc in counts:
            try:
                labels[desc] = self.label_of(desc)
            except ValueError as exc:
                raise RecordingError(path, str(exc)) from None
        return [
            Event(float(onset), desc, int(labels[desc]))
            for onset, desc in events
            if labels[desc] is not None
        ]
