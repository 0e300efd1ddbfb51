from django.apps import AppConfig


class StudiesConfig(AppConfig):
    """The browser manual-labelling study: participants, sessions, events, surveys, analysis."""

    name = "studies"
