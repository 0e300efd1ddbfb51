"""Where the project lives on disk, in one place, and the one function that edits ``sys.path``.

The science packages (``games``, ``eeg``, ``rl``, ``rig``) and ``errp`` are installed (``make``
installs the project into ``.venv``); the Django apps live in ``platform/``, a plain folder (no
``__init__.py``: the standard library's ``platform`` module stays importable), put on the path
by :func:`put_on_path` for ``manage.py``, the test plugin and the benchmarks, and by
``PYTHONPATH`` for the processes ``errp.processes`` starts.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
PLATFORM_DIR = REPO_ROOT / "platform"


def put_on_path(root: Path = REPO_ROOT) -> None:
    """Put ``<root>/platform`` (the Django apps) and ``<root>`` (the packages) first on
    ``sys.path``, each once. The only module outside the tests that edits ``sys.path``
    besides a benchmark that loads another tree (``tests/architecture/test_layout.py``)."""
    for path in (str(root), str(root / "platform")):
        if path not in sys.path:
            sys.path.insert(0, path)


def var_dir() -> Path:
    """The folder for run-time state (database, secret key, Redis pid and log, uploads).

    ``ERRP_VAR_DIR`` overrides the default ``<repo>/var``; tests point it at a temporary folder.
    """
    path = Path(os.environ.get("ERRP_VAR_DIR", REPO_ROOT / "var"))
    path.mkdir(parents=True, exist_ok=True)
    return path
