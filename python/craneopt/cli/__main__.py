"""``python -m craneopt.cli``."""

import sys

from . import main

sys.exit(main())
