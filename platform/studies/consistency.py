"""Warnings when a study's texts contradict its plan: the builder shows them beside the
preview (they do not stop a save; a researcher may mean it).

The default consent text said "After each of three parts" (until migration 0008); a study
with two paces has two parts, and a participant reading "three" is told something untrue. Checked: the number of
parts (words or digits before "part(s)", "block(s)", "round(s)", "section(s)"), the minutes
a text quotes against the estimated duration, the keys a text names against the study's
keys, and the paces a text quotes in seconds against the configured ones.
"""

from __future__ import annotations

import re

from studies.numbers import seconds_text

NUMBER_WORDS = {
    "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8,
    "nine": 9, "ten": 10, "single": 1, "both": 2,
}  # fmt: skip
_NUMBER = r"(\d+|" + "|".join(NUMBER_WORDS) + r")"
PARTS = re.compile(
    rf"\b{_NUMBER}\s+(?:short\s+|similar\s+|separate\s+)?(?:parts?|blocks?|rounds?|sections?)\b",
    re.IGNORECASE,
)
MINUTES = re.compile(r"\b(\d+)\s*(?:-|–|to)?\s*(\d+)?\s*(?:minutes?|mins?)\b", re.IGNORECASE)
KEYS = re.compile(
    r"\b(?i:press|key|keys|button)\s+(?:[\"'“‘«]([A-Za-z0-9])[\"'”’»]|([B-HJ-Z0-9])\b)"
)
"""A key a text names: quoted (``press "j"``) or a capital letter (``press J``; not A or I,
which are words)."""
PACES = re.compile(r"\b(\d+(?:\.\d+)?)\s*(?:s|sec|secs|seconds?)\b(?!\w)", re.IGNORECASE)

TEXT_FIELDS = (
    ("consent_text", "consent text"),
    ("instructions_text", "instructions"),
    ("completion_text", "completion text"),
)


def _number(word: str) -> int:
    return int(word) if word.isdigit() else NUMBER_WORDS[word.lower()]


def text_warnings(study, *, parts: int, minutes: int) -> list[dict]:
    """What the texts of ``study`` say that its plan contradicts.

    Parameters
    ----------
    study : Study (saved or not)
    parts, minutes : int
        The plan's number of parts and estimated minutes (``selectors.study_duration``).

    Returns
    -------
    list of dict
        ``{"field", "text": the words quoted, "message"}``, in reading order.
    """
    warnings = []
    keys = {study.key_correct.lower(), study.key_wrong.lower()}
    paces = {seconds_text(v) for v in study.intervals_s} | {
        seconds_text(study.practice_interval_s),
        seconds_text(study.lead_in_s),
    }
    for field, name in TEXT_FIELDS:
        text = getattr(study, field) or ""
        for match in PARTS.finditer(text):
            said = _number(match.group(1))
            if said != parts:
                warnings.append({
                    "field": field, "text": match.group(0),
                    "message": f"the {name} says “{match.group(0)}” but the study has "
                    f"{parts} part{'s' if parts != 1 else ''} (one per pace)",
                })  # fmt: skip
        for match in MINUTES.finditer(text):
            low = int(match.group(1))
            high = int(match.group(2) or low)
            if not (low * 0.75 <= minutes <= high * 1.25 + 1):
                warnings.append({
                    "field": field, "text": match.group(0),
                    "message": f"the {name} says “{match.group(0)}” but the study takes about "
                    f"{minutes} minute{'s' if minutes != 1 else ''}",
                })  # fmt: skip
        for match in KEYS.finditer(text):
            key = (match.group(1) or match.group(2)).lower()
            if key not in keys:
                warnings.append({
                    "field": field, "text": match.group(0),
                    "message": f"the {name} names the key “{key.upper()}” but the study's "
                    f"keys are {study.key_correct.upper()} (correct) and "
                    f"{study.key_wrong.upper()} (wrong)",
                })  # fmt: skip
        for match in PACES.finditer(text):
            value = seconds_text(match.group(1))
            if value not in paces:
                warnings.append({
                    "field": field, "text": match.group(0),
                    "message": f"the {name} quotes “{match.group(0)}” but the study's paces "
                    f"are {', '.join(seconds_text(v) for v in study.intervals_s)} s",
                })  # fmt: skip
    return warnings
