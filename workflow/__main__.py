"""``python -m workflow``: see :mod:`workflow.cli`."""

import sys

from .cli import main

sys.exit(main())
