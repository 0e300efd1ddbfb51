"""The tree's Python sources as the architecture checks read them."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SKIPPED = {".venv", "var", "tests", ".git", "node_modules", "__pycache__"}


def python_sources() -> list[Path]:
    """Every ``.py`` file of the tree outside the tests (and the venv, git, run-time state)."""
    found = []
    for folder, subfolders, files in os.walk(ROOT):
        subfolders[:] = [s for s in subfolders if s not in SKIPPED and not s.startswith(".")]
        found.extend(Path(folder) / f for f in files if f.endswith(".py"))
    return found
