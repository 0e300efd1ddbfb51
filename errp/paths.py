"""Where the project lives on disk, in one place."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
PLATFORM_DIR = REPO_ROOT / "platform"


def var_dir() -> Path:
    """The folder for run-time state (database, secret key, Redis pid and log, uploads).

    ``ERRP_VAR_DIR`` overrides the default ``<repo>/var``; tests point it at a temporary folder.
    """
    path = Path(os.environ.get("ERRP_VAR_DIR", REPO_ROOT / "var"))
    path.mkdir(parents=True, exist_ok=True)
    return path
