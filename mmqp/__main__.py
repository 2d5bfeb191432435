"""``python -m mmqp``: the command line, as the ``mmqp`` entry point."""

import sys

from .cli import main

sys.exit(main())
