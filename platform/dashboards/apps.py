from django.apps import AppConfig


class DashboardsConfig(AppConfig):
    """Staff pages."""

    name = "dashboards"
