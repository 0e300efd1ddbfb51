"""Data of the browser manual-labelling study.

A :class:`Study` is configured by staff (intervals, trials, p_correct, keys, texts, maze, survey
items). A person who consents becomes a :class:`Participant` (known only by an HMAC key) with
exactly one :class:`StudySession`, whose agent moves are drawn once (``plan``). The browser
sends :class:`MoveEvent` (one per move shown, with its response), :class:`SurveyResponse` (one
per instance) and :class:`TimingReport` records, each with a per-session sequence number;
:class:`BatchReceipt` logs every batch. A refusal of consent leaves only a
:class:`ConsentRefusal`.
"""

from __future__ import annotations

import uuid

from django.core.exceptions import ValidationError
from django.db import models

from studies import defaults


class Study(models.Model):
    """One manual-labelling study, as staff configure it."""

    slug = models.SlugField(unique=True, help_text="The study's address: /study/<slug>/")
    title = models.CharField(max_length=200)
    is_active = models.BooleanField(
        default=True, help_text="Participants can start only while the study is active."
    )
    consent_text = models.TextField(default=defaults.CONSENT_TEXT)
    instructions_text = models.TextField(default=defaults.INSTRUCTIONS_TEXT)
    completion_text = models.TextField(default=defaults.COMPLETION_TEXT)
    intervals_s = models.JSONField(
        default=defaults.default_intervals,
        help_text="Seconds between two moves, one instance each, e.g. [1.5, 1.0, 0.5].",
    )
    trials_per_instance = models.PositiveSmallIntegerField(default=defaults.TRIALS_PER_INSTANCE)
    p_correct = models.FloatField(
        default=defaults.P_CORRECT, help_text="Probability that a move of the agent is correct."
    )
    max_moves_per_trial = models.PositiveSmallIntegerField(default=defaults.MAX_MOVES_PER_TRIAL)
    lead_in_s = models.FloatField(
        default=defaults.LEAD_IN_S, help_text="Countdown before the first move of a trial."
    )
    practice_moves = models.PositiveSmallIntegerField(default=defaults.PRACTICE_MOVES)
    practice_interval_s = models.FloatField(default=defaults.PRACTICE_INTERVAL_S)
    key_correct = models.CharField(max_length=1, default=defaults.KEY_CORRECT)
    key_wrong = models.CharField(max_length=1, default=defaults.KEY_WRONG)
    maze = models.JSONField(
        default=defaults.default_maze,
        help_text='{"layout": ["0000...", ...], "start": [row, col], "target": [row, col]}',
    )
    survey_items = models.JSONField(default=defaults.default_survey_items)
    resume_window_minutes = models.PositiveIntegerField(
        default=defaults.RESUME_WINDOW_MINUTES,
        help_text="An unfinished session can be resumed for this long after its last contact.",
    )
    prolific_completion_code = models.CharField(
        max_length=40, blank=True, help_text="Prolific's completion code of this study."
    )
    completion_url = models.URLField(
        blank=True, help_text="Optional: where anonymous participants go after completing."
    )
    sessions_assigned = models.PositiveIntegerField(
        default=0, editable=False, help_text="Counter behind the counterbalanced orders."
    )
    quotas = models.JSONField(
        default=dict,
        blank=True,
        help_text='Most participants admitted per crowd source, e.g. {"prolific": 100, '
        '"mturk": 40}; a source not named has no limit. Withdrawn participants do not count.',
    )
    created_at = models.DateTimeField(auto_now_add=True)
    updated_at = models.DateTimeField(auto_now=True)

    class Meta:
        ordering = ["-created_at"]
        verbose_name_plural = "studies"

    def __str__(self) -> str:
        return f"{self.title} ({self.slug})"

    def clean(self) -> None:
        from studies.validation import validate_study_config

        errors = validate_study_config(
            intervals_s=self.intervals_s,
            trials_per_instance=self.trials_per_instance,
            p_correct=self.p_correct,
            max_moves_per_trial=self.max_moves_per_trial,
            lead_in_s=self.lead_in_s,
            practice_moves=self.practice_moves,
            practice_interval_s=self.practice_interval_s,
            key_correct=self.key_correct,
            key_wrong=self.key_wrong,
            maze=self.maze,
            survey_items=self.survey_items,
        )
        from studies.validation import validate_quotas

        try:
            validate_quotas(self.quotas)
        except ValueError as error:
            errors = {**(errors or {}), "quotas": str(error)}
        if errors:
            raise ValidationError(errors)


class Participant(models.Model):
    """A person, known only by ``key`` = HMAC-SHA256(server secret, source + worker id)."""

    class Source(models.TextChoices):
        PROLIFIC = "prolific", "Prolific"
        MTURK = "mturk", "Amazon Mechanical Turk"
        ANONYMOUS = "anonymous", "Anonymous link"

    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="participants")
    key = models.CharField(max_length=64, help_text="HMAC-SHA256 hex; never a worker id.")
    source = models.CharField(max_length=12, choices=Source.choices)
    created_at = models.DateTimeField(auto_now_add=True)
    withdrawn_at = models.DateTimeField(
        null=True,
        blank=True,
        help_text="When the person withdrew: their session and answers were deleted then; "
        "the key stays so the same person is not admitted again.",
    )

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["study", "key"], name="studies_one_take_per_person")
        ]

    def __str__(self) -> str:
        return f"{self.source}:{self.key[:12]}"


class StudySessionQuerySet(models.QuerySet):
    """The one home of the pilot filter: staff's pilot sessions (started from the signed
    pilot link) are not data, so every read of real data goes through :meth:`data` (or
    :func:`pilot_q` where a query reaches sessions through a relation). A test fails if a
    module of the app spells the filter out itself."""

    def data(self, *, include_pilot: bool = False) -> StudySessionQuerySet:
        """Real sessions only, or every session with ``include_pilot`` (then each row's
        ``pilot`` says which)."""
        return self if include_pilot else self.filter(pilot_q())

    def pilots(self) -> StudySessionQuerySet:
        return self.filter(pilot_q(pilot=True))


def pilot_q(prefix: str = "", *, pilot: bool = False, include_pilot: bool = False) -> models.Q:
    """The pilot filter as a ``Q`` through a relation: ``pilot_q("session__")`` keeps rows of
    real sessions (``pilot=True``: of pilot sessions; ``include_pilot``: no filter)."""
    if include_pilot:
        return models.Q()
    return models.Q(**{f"{prefix}pilot": pilot})


class StudySession(models.Model):
    """A participant's one run through the study."""

    objects = StudySessionQuerySet.as_manager()

    class Status(models.TextChoices):
        IN_PROGRESS = "in_progress", "in progress"
        COMPLETED = "completed", "completed"
        ABANDONED = "abandoned", "abandoned"

    public_id = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="sessions")
    participant = models.OneToOneField(
        Participant, on_delete=models.CASCADE, related_name="session"
    )
    token_hash = models.CharField(
        max_length=64, unique=True, help_text="SHA-256 of the participant's bearer token."
    )
    status = models.CharField(
        max_length=12, choices=Status.choices, default=Status.IN_PROGRESS, db_index=True
    )
    counterbalance = models.PositiveSmallIntegerField(
        help_text="Which permutation of the intervals this participant got."
    )
    order = models.JSONField(help_text="Intervals (s) in the order shown.")
    seed = models.BigIntegerField()
    plan = models.JSONField(help_text="Every move shown: practice and instances, with outcomes.")
    crowd = models.JSONField(
        default=dict,
        blank=True,
        help_text="Crowd-platform context without personal data (study/HIT ids, submit URL, "
        "HMACs of assignment/session ids).",
    )
    started_at = models.DateTimeField(auto_now_add=True)
    last_seen_at = models.DateTimeField(db_index=True)
    completed_at = models.DateTimeField(null=True, blank=True)
    resumes = models.PositiveIntegerField(default=0)
    pilot = models.BooleanField(
        default=False,
        db_index=True,
        help_text="Started from the staff's pilot link: kept apart from real data (left out "
        "of the dashboards, analyses, exports and quotas unless asked for).",
    )
    # Browser, screen and timing quality (from TimingReport records).
    user_agent = models.CharField(max_length=400, blank=True)
    browser = models.CharField(max_length=60, blank=True)
    os = models.CharField(max_length=60, blank=True)
    cross_origin_isolated = models.BooleanField(null=True)
    timer_resolution_ms = models.FloatField(null=True, blank=True)
    refresh_hz = models.FloatField(null=True, blank=True)
    frames = models.PositiveIntegerField(default=0)
    frame_interval_mean_ms = models.FloatField(null=True, blank=True)
    frame_interval_sd_ms = models.FloatField(null=True, blank=True)
    frame_interval_p95_ms = models.FloatField(null=True, blank=True)
    frame_interval_max_ms = models.FloatField(null=True, blank=True)
    dropped_frames = models.PositiveIntegerField(default=0)
    late_onsets = models.PositiveIntegerField(
        default=0, help_text="Moves painted more than one frame after their scheduled time."
    )
    hidden_count = models.PositiveIntegerField(
        default=0, help_text="Times the page was hidden (tab switch) during a trial."
    )
    poor_timing = models.BooleanField(default=False, db_index=True)
    timing_notes = models.JSONField(default=list, blank=True)
    frame_sums = models.JSONField(
        default=dict,
        blank=True,
        help_text="running sums of the frame reports, so each batch updates the statistics "
        "from its own reports (studies.browser_timing.add_frame_reports)",
    )
    implausible = models.JSONField(
        default=list,
        blank=True,
        help_text="why a completion was refused: moves faster than their schedule, no frames",
    )

    class Meta:
        ordering = ["-started_at"]

    def __str__(self) -> str:
        return f"{self.study.slug} session {self.public_id}"

    @property
    def n_instances(self) -> int:
        return len(self.plan["instances"])

    def planned_moves(self) -> int:
        """Moves of the main phase (all instances), the count completion requires."""
        return sum(len(trial) for inst in self.plan["instances"] for trial in inst["trials"])


class MoveEvent(models.Model):
    """One move of the agent as shown to the participant, and their response to it.

    ``onset_ms`` is the ``requestAnimationFrame`` timestamp of the first frame showing the
    move and ``response_ts_ms`` the keydown ``event.timeStamp``, both in ms on the page's
    ``performance`` clock whose origin (Unix ms) is ``time_origin_ms``. ``latency_ms`` is their
    difference, rounded to 0.1 ms on the server.
    """

    class Phase(models.TextChoices):
        PRACTICE = "practice"
        MAIN = "main"

    class Response(models.TextChoices):
        CORRECT = "correct"
        WRONG = "wrong"

    session = models.ForeignKey(StudySession, on_delete=models.CASCADE, related_name="moves")
    seq = models.PositiveIntegerField()
    phase = models.CharField(max_length=8, choices=Phase.choices)
    instance = models.PositiveSmallIntegerField(help_text="Position in the session's order.")
    interval_s = models.FloatField()
    trial = models.PositiveSmallIntegerField()
    move = models.PositiveSmallIntegerField()
    action = models.PositiveSmallIntegerField()
    outcome = models.CharField(max_length=12)
    correct = models.BooleanField(help_text="The agent's move was correct (oracle).")
    onset_ms = models.FloatField()
    scheduled_ms = models.FloatField(null=True, blank=True)
    time_origin_ms = models.FloatField(null=True, blank=True)
    response = models.CharField(max_length=8, choices=Response.choices, null=True, blank=True)
    response_ts_ms = models.FloatField(null=True, blank=True)
    latency_ms = models.DecimalField(max_digits=8, decimal_places=1, null=True, blank=True)
    extra_presses = models.PositiveSmallIntegerField(default=0)
    interrupted = models.BooleanField(
        default=False, help_text="The page was left while this move was on screen."
    )
    received_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(
                fields=["session", "phase", "instance", "trial", "move"], name="studies_move_once"
            ),
            models.UniqueConstraint(fields=["session", "seq"], name="studies_move_seq_once"),
        ]
        ordering = ["session_id", "phase", "instance", "trial", "move"]

    @property
    def response_correct(self) -> bool | None:
        """Whether the label matches the oracle (None without a response)."""
        if self.response is None:
            return None
        return (self.response == self.Response.CORRECT) == self.correct


class SurveyResponse(models.Model):
    """A participant's answers to the survey after one instance."""

    session = models.ForeignKey(StudySession, on_delete=models.CASCADE, related_name="surveys")
    seq = models.PositiveIntegerField()
    instance = models.PositiveSmallIntegerField()
    interval_s = models.FloatField()
    answers = models.JSONField()
    received_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["session", "instance"], name="studies_survey_once"),
            models.UniqueConstraint(fields=["session", "seq"], name="studies_survey_seq_once"),
        ]
        ordering = ["session_id", "instance"]


class TimingReport(models.Model):
    """What the browser measured: its environment (``env``) or frame statistics (``frames``)."""

    class Kind(models.TextChoices):
        ENV = "env"
        FRAMES = "frames"

    session = models.ForeignKey(
        StudySession, on_delete=models.CASCADE, related_name="timing_reports"
    )
    seq = models.PositiveIntegerField()
    kind = models.CharField(max_length=8, choices=Kind.choices)
    data = models.JSONField()
    received_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["session", "seq"], name="studies_timing_seq_once")
        ]


class BatchReceipt(models.Model):
    """Log of the batches a session sent: re-sent batches are counted, never stored twice."""

    session = models.ForeignKey(StudySession, on_delete=models.CASCADE, related_name="batches")
    batch = models.PositiveIntegerField()
    records = models.PositiveIntegerField()
    stored = models.PositiveIntegerField()
    duplicates = models.PositiveIntegerField()
    deliveries = models.PositiveIntegerField(default=1)
    first_received_at = models.DateTimeField(auto_now_add=True)
    last_received_at = models.DateTimeField(auto_now=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["session", "batch"], name="studies_batch_once")
        ]


class ConsentRefusal(models.Model):
    """Someone declined consent: only the fact, its time and the link type are kept."""

    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="refusals")
    source = models.CharField(max_length=12, choices=Participant.Source.choices)
    created_at = models.DateTimeField(auto_now_add=True)


class AuditEntry(models.Model):
    """One line of a study's data-protection log: who withdrew or erased which participant's
    data, when, and how much was deleted. Holds no personal data: the participant is named by
    its row id and the first characters of its (already pseudonymous) key."""

    class Action(models.TextChoices):
        WITHDRAW = "withdraw", "Withdrew (data deleted, key kept)"
        ERASE = "erase", "Erased (data and key deleted)"

    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="audit_entries")
    action = models.CharField(max_length=10, choices=Action.choices)
    participant_ref = models.CharField(max_length=40)
    actor = models.CharField(max_length=150, help_text="the staff username")
    reason = models.CharField(max_length=300, blank=True)
    deleted = models.JSONField(default=dict, help_text="rows deleted, by kind")
    at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["-at", "-id"]

    def __str__(self) -> str:
        return f"{self.at:%Y-%m-%d %H:%M} {self.actor} {self.action} {self.participant_ref}"
