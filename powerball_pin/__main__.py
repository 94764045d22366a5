"""``python -m powerball_pin`` is the ``powerball`` command."""

import sys

from .cli import main

sys.exit(main())
