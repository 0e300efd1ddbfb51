"""EEG sessions uploaded from lab rigs, the subjects they record and the rigs that send them."""

from __future__ import annotations

from django.conf import settings as django_settings
from django.core.validators import RegexValidator
from django.db import models

from games.sap import GAMES as SAP_GAMES

GAMES = [(game, game.title()) for game in SAP_GAMES]  # choices, in marker-code order

subject_code_validator = RegexValidator(
    r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$",
    "a subject code is 1-32 letters, digits, '_' or '-' (a pseudonym, never a name)",
)


class Subject(models.Model):
    """A pseudonymous participant of EEG sessions (``S01``); no personal data."""

    code = models.CharField(max_length=32, unique=True, validators=[subject_code_validator])
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["code"]

    def __str__(self) -> str:
        return self.code


class Rig(models.Model):
    """A lab PC with an amplifier that uploads sessions with its API token (stored hashed)."""

    name = models.CharField(max_length=64, unique=True)
    token_hash = models.CharField(max_length=64, unique=True)
    token_prefix = models.CharField(
        max_length=8, help_text="first characters, to tell tokens apart"
    )
    active = models.BooleanField(default=True)
    created_at = models.DateTimeField(auto_now_add=True)
    last_used_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["name"]

    def __str__(self) -> str:
        return self.name


class Recording(models.Model):
    """One EEG session: the original file exactly as uploaded, a normalised FIF copy, and
    what validation found."""

    subject = models.ForeignKey(Subject, on_delete=models.PROTECT, related_name="recordings")
    game = models.CharField(
        max_length=10,
        choices=GAMES,
        blank=True,
        help_text="the game of ErrP Lab's own markers; empty for a recording of another task",
    )
    task = models.CharField(
        max_length=64,
        blank=True,
        db_index=True,
        help_text="the dataset's own task (e.g. 'oddball') of a recording whose events are "
        "mapped; empty for ErrP Lab's games",
    )
    event_mapping = models.JSONField(
        null=True,
        blank=True,
        help_text="{'error': [codes], 'correct': [codes]}: which of the file's own events are "
        "errors and which correct (eeg.events.EventMapping); null for sap/v1 markers",
    )
    rig = models.ForeignKey(Rig, null=True, blank=True, on_delete=models.SET_NULL)
    uploaded_by = models.ForeignKey(
        django_settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL
    )
    recorded_at = models.DateTimeField(null=True, blank=True)
    uploaded_at = models.DateTimeField(auto_now_add=True)

    file_format = models.CharField(max_length=20)
    original_name = models.CharField(max_length=200, help_text="the client's name, display only")
    original = models.FileField(max_length=300)
    normalised = models.FileField(max_length=300)
    size_bytes = models.BigIntegerField()
    stored_bytes = models.BigIntegerField(
        default=0, help_text="bytes this recording occupies in storage (original + FIF copy)"
    )
    sha256 = models.CharField(max_length=64, unique=True)
    fingerprint = models.CharField(
        max_length=64,
        blank=True,
        db_index=True,
        help_text="hash of what every copy of the session shares (sampling rate, EEG channel "
        "names), whatever its format; the signal sketch tells copies apart from sessions",
    )
    signal_sketch = models.JSONField(
        default=dict,
        blank=True,
        help_text="samples at fixed positions (0.1 uV) and event onsets (samples): "
        "recordings.fingerprint compares them within the writers' resolution",
    )
    simulated = models.BooleanField(
        default=False, help_text="written by ErrP Lab's simulated observer (eeg.simulate)"
    )
    provenance = models.JSONField(
        default=dict,
        blank=True,
        help_text="where the recording comes from: 'source' (file or uploader), the file's "
        "description, the simulator's parameters when the file says them",
    )

    sfreq = models.FloatField()
    n_channels = models.PositiveIntegerField()
    channel_names = models.JSONField(default=list)
    duration_s = models.FloatField()
    n_markers = models.PositiveIntegerField()
    error_fraction = models.FloatField()
    report = models.JSONField(default=dict, help_text="validation checks, channel quality, figures")

    class Meta:
        ordering = ["-uploaded_at", "-id"]

    def __str__(self) -> str:
        return f"{self.subject} {self.task_name} ({self.original_name})"

    @property
    def task_name(self) -> str:
        """What the recording's epochs are grouped by: its game, or its task."""
        return self.game or self.task or "custom"
