"""``python -m mamr_cosim.cli``."""

import sys

from . import main

sys.exit(main())
