"""``python -m errp``: the ``errp`` command, for environments without the console script."""

import sys

from errp.cli import main

sys.exit(main())
