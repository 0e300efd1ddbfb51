"""The staff study builder's form: every setting of a study, checked as the model checks it
(:meth:`studies.models.Study.clean`), so a study that saves is one that runs."""

from __future__ import annotations

from django import forms

from studies.models import Study


class IntervalsField(forms.CharField):
    """Paces as a person types them, ``"1, 0.5"`` (seconds), into ``[1.0, 0.5]``."""

    def prepare_value(self, value):
        if isinstance(value, list):
            return ", ".join(f"{v:g}" for v in value)
        return value

    def to_python(self, value):
        text = super().to_python(value)
        try:
            return [float(part) for part in text.replace(";", ",").split(",") if part.strip()]
        except ValueError:
            raise forms.ValidationError(
                "give the paces as seconds separated by commas, e.g. 1, 0.5"
            ) from None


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
        widgets = {
            "maze": forms.Textarea(attrs={"rows": 6, "class": "code"}),
            "survey_items": forms.Textarea(attrs={"rows": 8, "class": "code"}),
            "quotas": forms.Textarea(attrs={"rows": 2, "class": "code"}),
            "consent_text": forms.Textarea(attrs={"rows": 8}),
            "instructions_text": forms.Textarea(attrs={"rows": 5}),
            "completion_text": forms.Textarea(attrs={"rows": 3}),
        }
