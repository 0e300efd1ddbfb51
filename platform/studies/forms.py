"""The staff study builder's form: every setting of a study, checked as the model checks it
(:meth:`studies.models.Study.clean`), so a study that saves is one that runs.

Labels are what a researcher reads (with units), not field names; the maze and the survey
have a structured editor in the page (``static/studies/builder.js``) that writes the JSON
fields, which stay editable as an advanced option. Broken JSON is reported with its line and
column. A new study starts as a draft (inactive): staff activate it once piloted.
"""

from __future__ import annotations

import json

from django import forms

from studies.models import Study
from studies.numbers import seconds_text


class IntervalsField(forms.CharField):
    """Paces as a person types them, ``"1, 0.5"`` (seconds), into ``[1.0, 0.5]``."""

    def prepare_value(self, value):
        if isinstance(value, list):
            return ", ".join(seconds_text(v) for v in value)
        return value

    def to_python(self, value):
        text = super().to_python(value)
        try:
            return [float(part) for part in text.replace(";", ",").split(",") if part.strip()]
        except ValueError:
            raise forms.ValidationError(
                "give the paces as seconds separated by commas, e.g. 1, 0.5"
            ) from None


def json_error_text(text: str, error: json.JSONDecodeError) -> str:
    """A JSON syntax error as a person can find it: line, column, what is wrong, and the
    line itself with a caret under the place."""
    lines = text.splitlines() or [""]
    line = lines[min(error.lineno, len(lines)) - 1]
    shown = line if len(line) <= 80 else line[max(0, error.colno - 40) : error.colno + 40]
    caret_at = error.colno - 1 if len(line) <= 80 else min(error.colno - 1, 39)
    return (
        f"not valid JSON: line {error.lineno}, column {error.colno}: {error.msg}\n"
        f"{shown}\n{' ' * caret_at}^"
    )


class LocatedJSONField(forms.JSONField):
    """A JSON field whose syntax errors say where (line and column), not only "Enter a
    valid JSON."."""

    def prepare_value(self, value):
        if isinstance(value, str):  # forms.fields.InvalidJSONInput is a str: shown as typed
            return value
        return json.dumps(value, ensure_ascii=False, indent=1, cls=self.encoder)

    def to_python(self, value):
        if self.disabled or value in self.empty_values or not isinstance(value, str):
            return super().to_python(value)
        try:
            json.loads(value, cls=self.decoder)
        except json.JSONDecodeError as error:
            raise forms.ValidationError(json_error_text(value, error), code="invalid") from None
        return super().to_python(value)


LABELS = {
    "slug": "Address (the study's link is /study/<address>/)",
    "title": "Title participants see",
    "is_active": "Active: participants can start it",
    "trials_per_instance": "Trials per part",
    "max_moves_per_trial": "Most moves in one trial",
    "p_correct": "Share of correct moves (probability, 0 to 1)",
    "lead_in_s": "Countdown before each trial (seconds)",
    "practice_moves": "Practice moves before the first part",
    "practice_interval_s": "Pace of the practice (seconds between moves)",
    "key_correct": "Key for a correct move",
    "key_wrong": "Key for a wrong move",
    "maze": "Maze (advanced: as JSON)",
    "survey_items": "Questions after each part (advanced: as JSON)",
    "consent_text": "Consent text",
    "instructions_text": "Instructions",
    "completion_text": "Text after the last part",
    "resume_window_minutes": "Time to resume an interrupted session (minutes)",
    "prolific_completion_code": "Prolific completion code",
    "completion_url": "Where anonymous participants go at the end (URL, optional)",
    "quotas": "Quotas per crowd source (JSON, optional)",
}

HELP = {
    "is_active": "A new study is a draft: only its pilot link opens it until you tick this.",
    "p_correct": "e.g. 0.8: four of five moves of the agent are correct, as in the paper",
    "trials_per_instance": "each part shows the maze this many times at its pace",
    "max_moves_per_trial": "a trial ends at the target or after this many moves",
    "lead_in_s": "a countdown shown before the first move of every trial",
    "key_correct": "one lower-case letter or digit",
    "key_wrong": "one lower-case letter or digit, not the same as the correct key",
    "maze": "layout rows of 1 (free) and 0 (wall), start and target as [row, column] "
    "counted from 0; the editor above writes it",
    "survey_items": "a list of questions: key, type (likert, yesno, choice, text), text, and "
    "min / max / labels (likert) or options (choice); the editor above writes it",
    "quotas": 'most participants admitted per source, e.g. {"prolific": 100}',
}


class StudyForm(forms.ModelForm):
    intervals_s = IntervalsField(
        label="Paces (seconds between moves, one part per pace)",
        help_text="e.g. 1, 0.5: each part shows the agent at one pace, in a counterbalanced order",
    )

    class Meta:
        model = Study
        fields = [
            "slug", "title", "is_active", "intervals_s", "trials_per_instance",
            "max_moves_per_trial", "p_correct", "lead_in_s", "practice_moves",
            "practice_interval_s", "key_correct", "key_wrong", "maze", "survey_items",
            "consent_text", "instructions_text", "completion_text", "resume_window_minutes",
            "prolific_completion_code", "completion_url", "quotas",
        ]  # fmt: skip
        field_classes = {
            "maze": LocatedJSONField,
            "survey_items": LocatedJSONField,
            "quotas": LocatedJSONField,
        }
        labels = LABELS
        help_texts = HELP
        widgets = {
            "maze": forms.Textarea(attrs={"rows": 6, "class": "code", "spellcheck": "false"}),
            "survey_items": forms.Textarea(
                attrs={"rows": 8, "class": "code", "spellcheck": "false"}
            ),
            "quotas": forms.Textarea(attrs={"rows": 2, "class": "code", "spellcheck": "false"}),
            "consent_text": forms.Textarea(attrs={"rows": 8}),
            "instructions_text": forms.Textarea(attrs={"rows": 5}),
            "completion_text": forms.Textarea(attrs={"rows": 3}),
        }

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.instance.pk is None and not self.is_bound:
            self.initial["is_active"] = False  # a new study is a draft until staff activate it

    STRUCTURED = ("maze", "survey_items")
    """Fields the page's structured editor writes (shown under "advanced" as JSON)."""
