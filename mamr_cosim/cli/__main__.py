"""``python -m mamr_cosim.cli``.

The process ends with ``os._exit`` once the command has returned and its output is flushed:
pythonfmu's library (C++, never unloaded by glibc) can abort a Python host at its very exit
with "corrupted double-linked list" after every FMU was freed and every result written (README,
"Known defect"); the test suite ends the same way (tests/conftest.py).
"""

import os
import sys

from . import main

code = main()
sys.stdout.flush()
sys.stderr.flush()
os._exit(0 if code is None else code if isinstance(code, int) else 1)
