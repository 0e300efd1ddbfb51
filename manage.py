#!/usr/bin/env python
"""Django's command-line utility for the ErrP Lab platform.

``platform/`` is put on ``sys.path`` (it is a plain folder, not a package, so the standard
library's ``platform`` module stays importable), and the repository root for the science
packages.
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent


def main() -> None:
    sys.path[:0] = [str(ROOT / "platform"), str(ROOT)]
    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")
    from django.core.management import execute_from_command_line

    execute_from_command_line(sys.argv)


if __name__ == "__main__":
    main()
