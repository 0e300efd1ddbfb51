"""System checks of the platform's configuration (``manage.py check``, run at every start)."""

from __future__ import annotations

import importlib.util

from django.conf import settings
from django.core.checks import Error, register


@register()
def media_storage_check(app_configs=None, **kwargs) -> list:
    """``ERRP_MEDIA_STORAGE=s3`` needs django-storages and boto3, which are optional."""
    backend = settings.STORAGES.get("default", {}).get("BACKEND", "")
    if not backend.startswith("storages."):
        return []
    missing = [name for name in ("storages", "boto3") if importlib.util.find_spec(name) is None]
    if not missing:
        return []
    return [
        Error(
            f"ERRP_MEDIA_STORAGE=s3 uses {backend}, but {' and '.join(missing)} is not installed",
            hint="install the optional extra: pip install -e '.[s3]' (django-storages[s3])",
            id="errp.E001",
        )
    ]
