#!/usr/bin/env python
"""Django's command-line utility for the ErrP Lab platform.

``platform/`` and the repository root go on ``sys.path`` through ``errp.paths.put_on_path``
(``platform/`` is a plain folder, not a package, so the standard library's ``platform``
module stays importable).
"""

import os
import sys


def main() -> None:
    from errp.paths import put_on_path

    put_on_path()
    os.environ.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")
    from django.core.management import execute_from_command_line

    execute_from_command_line(sys.argv)


if __name__ == "__main__":
    main()
