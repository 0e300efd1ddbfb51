"""How a participant arrived: Prolific, Amazon Mechanical Turk (ExternalQuestion) or a plain
anonymous link, read from the study link's query string.

- Prolific appends ``PROLIFIC_PID``, ``STUDY_ID`` and ``SESSION_ID``; at the end the participant
  is sent to ``https://app.prolific.com/submissions/complete?cc=<the study's code>``.
- MTurk's ExternalQuestion appends ``workerId``, ``assignmentId``, ``hitId`` and
  ``turkSubmitTo``; while a worker only previews the HIT, ``assignmentId`` is
  ``ASSIGNMENT_ID_NOT_AVAILABLE`` (show the task, collect nothing). At the end the page posts
  ``assignmentId`` (and at least one more field) to ``<turkSubmitTo>/mturk/externalSubmit``.

Worker ids become the HMAC participant key at once; assignment and Prolific session ids are
kept only as HMACs too. The raw ``assignmentId`` is handed back to the browser (which must post
it to MTurk) but never stored on the server.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from django.conf import settings

from studies.keys import participant_key

MTURK_PREVIEW = "ASSIGNMENT_ID_NOT_AVAILABLE"
ID_PATTERN = re.compile(r"^[A-Za-z0-9_\-]{1,100}$")


class EntryError(ValueError):
    """The link's parameters are malformed (the page explains which one)."""


@dataclass
class Entry:
    source: str
    key: str | None = None
    crowd: dict = field(default_factory=dict)
    assignment_id: str | None = None
    preview: bool = False
    pilot: bool = False
    """Entered by the staff's signed pilot link (:func:`pilot_link_token`)."""

    def as_signed_payload(self) -> dict:
        return {
            "source": self.source,
            "key": self.key,
            "crowd": self.crowd,
            "assignment_id": self.assignment_id,
            "pilot": self.pilot,
        }

    @classmethod
    def from_signed_payload(cls, data: dict) -> Entry:
        return cls(
            source=data["source"],
            key=data.get("key"),
            crowd=dict(data.get("crowd") or {}),
            assignment_id=data.get("assignment_id"),
            pilot=bool(data.get("pilot", False)),
        )


PILOT_LINK_MAX_AGE_S = 14 * 24 * 3600
"""A pilot link works for two weeks after staff made it."""


def pilot_link_token(slug: str) -> str:
    """The ``pilot`` value of a study's pilot link: signed for this study, so a participant
    cannot make their session a pilot (and drop it from the data) by editing the link."""
    from django.core import signing

    return signing.dumps({"study": slug}, salt=f"studies.pilot:{slug}")


def pilot_entry(slug: str, token: str) -> Entry:
    """The entry of a pilot link (EntryError when the token is not this study's or expired)."""
    from django.core import signing

    try:
        data = signing.loads(token, salt=f"studies.pilot:{slug}", max_age=PILOT_LINK_MAX_AGE_S)
    except signing.BadSignature:
        raise EntryError("this pilot link is not valid for this study (or has expired)") from None
    if data.get("study") != slug:
        raise EntryError("this pilot link is for another study")
    return Entry(source="anonymous", pilot=True)


def _id(params, name: str, *, required: bool = True) -> str | None:
    value = params.get(name, "").strip()
    if not value:
        if required:
            raise EntryError(f"the link lacks {name}")
        return None
    if not ID_PATTERN.match(value):
        raise EntryError(f"{name} in the link is malformed")
    return value


def mturk_submit_origin(value: str) -> str:
    """The ``turkSubmitTo`` origin if it is one of ``STUDIES_MTURK_SUBMIT_HOSTS``.

    Anything else is refused: the completion page posts a form there, so an arbitrary value
    would make the study an open redirect.
    """
    parts = urlsplit(value.strip())
    origin = f"{parts.scheme}://{parts.netloc}".lower()
    if origin not in [h.lower() for h in settings.STUDIES_MTURK_SUBMIT_HOSTS]:
        raise EntryError("turkSubmitTo is not an Amazon Mechanical Turk address")
    return origin


def parse_entry(params) -> Entry:
    """Read the crowd-platform parameters of a study link.

    Raises
    ------
    EntryError
        For malformed ids or a ``turkSubmitTo`` outside the allowed MTurk hosts.
    """
    if "PROLIFIC_PID" in params:
        pid = _id(params, "PROLIFIC_PID")
        crowd = {"study_id": _id(params, "STUDY_ID", required=False)}
        session_id = _id(params, "SESSION_ID", required=False)
        if session_id:
            crowd["session_key"] = participant_key(source="prolific-session", worker_id=session_id)
        return Entry(
            source="prolific", key=participant_key(source="prolific", worker_id=pid), crowd=crowd
        )
    if "assignmentId" in params or "workerId" in params:
        assignment = params.get("assignmentId", "").strip()
        if assignment == MTURK_PREVIEW:
            return Entry(source="mturk", preview=True)
        worker = _id(params, "workerId")
        assignment = _id(params, "assignmentId")
        crowd = {
            "hit_id": _id(params, "hitId", required=False),
            "assignment_key": participant_key(source="mturk-assignment", worker_id=assignment),
            "turk_submit_to": mturk_submit_origin(params.get("turkSubmitTo", "")),
        }
        return Entry(
            source="mturk",
            key=participant_key(source="mturk", worker_id=worker),
            crowd=crowd,
            assignment_id=assignment,
        )
    return Entry(source="anonymous")
