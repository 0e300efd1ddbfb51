from django.contrib import admin

from jobs.models import Job, JobArtifact


@admin.register(Job)
class JobAdmin(admin.ModelAdmin):
    list_display = ("id", "kind", "status", "progress", "attempts", "created_at", "finished_at")
    list_filter = ("kind", "status")
    readonly_fields = ("task_id", "worker", "attempts", "heartbeat_at", "result", "log_tail")


admin.site.register(JobArtifact)
