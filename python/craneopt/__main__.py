"""``python -m craneopt``: the command line (see :mod:`craneopt.cli`)."""

import sys

from .cli import main

sys.exit(main())
