"""Admin: staff create and edit studies here (every field is validated by ``Study.clean``);
sessions and their data are shown read-only."""

from django.contrib import admin
from django.db import models
from django.urls import reverse
from django.utils.html import format_html

from studies.models import ConsentRefusal, MoveEvent, Study, StudySession, SurveyResponse


@admin.register(Study)
class StudyAdmin(admin.ModelAdmin):
    list_display = ("slug", "title", "is_active", "intervals_s", "trials_per_instance", "links")
    list_filter = ("is_active",)
    search_fields = ("slug", "title")
    prepopulated_fields = {"slug": ("title",)}
    formfield_overrides = {models.URLField: {"assume_scheme": "https"}}

    def get_changeform_initial_data(self, request):
        """A study added here is a draft too, until staff tick "active"."""
        return {**super().get_changeform_initial_data(request), "is_active": False}

    fieldsets = (
        (None, {"fields": ("slug", "title", "is_active")}),
        (
            "Design",
            {
                "fields": (
                    "intervals_s",
                    "trials_per_instance",
                    "p_correct",
                    "max_moves_per_trial",
                    "lead_in_s",
                    "practice_moves",
                    "practice_interval_s",
                    "key_correct",
                    "key_wrong",
                    "maze",
                )
            },
        ),
        ("Texts", {"fields": ("consent_text", "instructions_text", "completion_text")}),
        ("Survey", {"fields": ("survey_items",)}),
        (
            "Participants",
            {"fields": ("resume_window_minutes", "prolific_completion_code", "completion_url")},
        ),
    )

    @admin.display(description="pages")
    def links(self, study):
        return format_html(
            '<a href="{}">participant link</a> · <a href="{}">dashboard</a>',
            reverse("studies:entry", args=[study.slug]),
            reverse("studies:staff-dashboard", args=[study.slug]),
        )


class ReadOnly(admin.ModelAdmin):
    def has_add_permission(self, request, obj=None):
        return False

    def has_change_permission(self, request, obj=None):
        return False


@admin.register(StudySession)
class StudySessionAdmin(ReadOnly):
    list_display = ("public_id", "study", "status", "counterbalance", "browser", "poor_timing")
    list_filter = ("study", "status", "poor_timing")
    exclude = ("token_hash", "plan")


@admin.register(MoveEvent)
class MoveEventAdmin(ReadOnly):
    list_display = ("session", "phase", "instance", "trial", "move", "correct", "response")
    list_filter = ("phase", "correct", "response")


@admin.register(SurveyResponse)
class SurveyResponseAdmin(ReadOnly):
    list_display = ("session", "instance", "interval_s", "received_at")


@admin.register(ConsentRefusal)
class ConsentRefusalAdmin(ReadOnly):
    list_display = ("study", "source", "created_at")
