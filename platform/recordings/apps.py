from django.apps import AppConfig


class RecordingsConfig(AppConfig):
    """EEG sessions from lab rigs: subjects, rigs and their tokens, uploads, validation."""

    name = "recordings"
