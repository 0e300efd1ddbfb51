from django.contrib import admin

from recordings.models import Recording, Rig, Subject


@admin.register(Recording)
class RecordingAdmin(admin.ModelAdmin):
    list_display = (
        "id", "subject", "game", "task", "simulated", "file_format", "n_markers", "uploaded_at",
    )  # fmt: skip
    list_filter = ("game", "task", "simulated", "file_format")
    readonly_fields = (
        "sha256", "fingerprint", "signal_sketch", "event_mapping", "provenance", "original",
        "normalised", "report",
    )  # fmt: skip


@admin.register(Rig)
class RigAdmin(admin.ModelAdmin):
    list_display = ("name", "token_prefix", "active", "last_used_at")
    readonly_fields = ("token_hash", "token_prefix")


admin.site.register(Subject)
