from django.contrib import admin

from recordings.models import Recording, Rig, Subject


@admin.register(Recording)
class RecordingAdmin(admin.ModelAdmin):
    list_display = ("id", "subject", "game", "file_format", "n_markers", "uploaded_at")
    list_filter = ("game", "file_format")
    readonly_fields = ("sha256", "original", "normalised", "report")


@admin.register(Rig)
class RigAdmin(admin.ModelAdmin):
    list_display = ("name", "token_prefix", "active", "last_used_at")
    readonly_fields = ("token_hash", "token_prefix")


admin.site.register(Subject)
