"""Job records: one row per piece of background work, its settings, progress and results."""

from __future__ import annotations

from django.conf import settings as django_settings
from django.db import models


class Job(models.Model):
    """A decoder / zero-shot / RL / reproduction job run by Celery workers.

    The row is the source of truth: tasks only carry the job id, read the settings from here,
    and write progress and results back, so a task that runs twice (late acks, retries) finds
    the job already finished and does nothing.
    """

    class Kind(models.TextChoices):
        DIAGNOSTIC = "diagnostic", "Diagnostic (counts through steps; tests the queue)"
        DEMO_LAB = "demo_lab", "Seed the demo lab (simulated cohort sessions)"
        DECODER = "decoder", "Train a decoder"
        ZEROSHOT = "zeroshot", "Zero-shot matrix"
        SUBJECTIVITY = "subjectivity", "Subjectivity analyses (one game, several subjects)"
        RL = "rl", "RL experiment"
        RL_RUN = "rl_run", "One RL run (part of an RL experiment)"
        REPRODUCE = "reproduce", "Reproduce the paper"
        REPRODUCE_DECODING = (
            "reproduce_decoding",
            "The decoding stage of a paper reproduction (part of one)",
        )

    class Status(models.TextChoices):
        QUEUED = "queued"
        RUNNING = "running"
        SUCCEEDED = "succeeded"
        FAILED = "failed"
        CANCELLED = "cancelled"

    FINISHED = (Status.SUCCEEDED, Status.FAILED, Status.CANCELLED)

    kind = models.CharField(max_length=20, choices=Kind.choices)
    status = models.CharField(max_length=12, choices=Status.choices, default=Status.QUEUED)
    settings = models.JSONField(default=dict, help_text="the typed settings, as JSON")
    parent = models.ForeignKey(
        "self", null=True, blank=True, on_delete=models.CASCADE, related_name="children"
    )
    created_by = models.ForeignKey(
        django_settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL
    )
    queue = models.CharField(max_length=20, default="default")
    task_id = models.CharField(max_length=64, blank=True)
    worker = models.CharField(max_length=200, blank=True, help_text="host:pid of the last run")
    attempts = models.PositiveIntegerField(default=0)
    max_attempts = models.PositiveIntegerField(default=3)
    cancel_requested = models.BooleanField(default=False)

    progress = models.FloatField(default=0.0, help_text="fraction done, 0..1")
    message = models.CharField(
        max_length=200, blank=True, help_text="current step, e.g. 'fold 3/10'"
    )
    eta_seconds = models.FloatField(null=True, blank=True)
    log_tail = models.TextField(blank=True)
    result = models.JSONField(null=True, blank=True)
    error = models.TextField(blank=True)
    history = models.TextField(
        blank=True,
        help_text="what happened to its attempts, one line each (a worker thought lost, a "
        "restart, a late result kept), oldest first",
    )

    created_at = models.DateTimeField(auto_now_add=True)
    started_at = models.DateTimeField(null=True, blank=True)
    heartbeat_at = models.DateTimeField(
        null=True, blank=True, help_text="last beat of the worker process running it"
    )
    lost_at = models.DateTimeField(
        null=True, blank=True, help_text="when its worker was last judged lost (it was reaped)"
    )
    finished_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["-created_at", "-id"]
        indexes = [models.Index(fields=["status", "kind"])]

    def __str__(self) -> str:
        return f"job {self.pk} {self.kind} ({self.status})"

    @property
    def finished(self) -> bool:
        return self.status in self.FINISHED

    @property
    def duration_s(self) -> float | None:
        """Seconds from start to finish (to now while it runs); None before it starts."""
        if self.started_at is None:
            return None
        from django.utils import timezone

        end = self.finished_at or timezone.now()
        return max(0.0, (end - self.started_at).total_seconds())

    @property
    def group_name(self) -> str:
        """The Channels group that receives this job's progress events."""
        return f"job-{self.pk}"


class JobArtifact(models.Model):
    """A file a job produced (figure, model, CSV), stored under MEDIA_ROOT/jobs/<id>/."""

    job = models.ForeignKey(Job, on_delete=models.CASCADE, related_name="artifacts")
    name = models.CharField(max_length=120)
    file = models.FileField(upload_to="jobs/")
    content_type = models.CharField(max_length=80, default="application/octet-stream")
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [models.UniqueConstraint(fields=["job", "name"], name="unique_artifact")]


class ApiToken(models.Model):
    """A staff member's token for the jobs API (``Authorization: Token <token>``), so a
    notebook or script can start jobs and read their results. Stored only as a SHA-256
    hash; it acts with its user's rights and stops working when the user stops being
    active staff or the token is revoked."""

    user = models.ForeignKey(
        django_settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="api_tokens"
    )
    name = models.CharField(max_length=100, help_text="what it is for, e.g. 'analysis notebook'")
    token_hash = models.CharField(max_length=64, unique=True)
    token_prefix = models.CharField(max_length=8, help_text="the first characters, to tell apart")
    active = models.BooleanField(default=True)
    created_at = models.DateTimeField(auto_now_add=True)
    last_used_at = models.DateTimeField(null=True, blank=True)

    def __str__(self) -> str:
        return f"API token {self.token_prefix}… of {self.user} ({self.name})"
