from django.apps import AppConfig


class RecordingsConfig(AppConfig):
    """EEG sessions from lab rigs: subjects, rigs and their tokens, uploads, validation."""

    name = "recordings"

    def ready(self) -> None:
        # Say at start how uploads will be read (logged at ERROR where the kernel cannot
        # confine the reader): an operator learns it before the first upload is refused.
        from recordings.sandbox import confinement_status

        confinement_status()
