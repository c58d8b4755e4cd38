"""``python -m mamr_cosim.cli``: the same entry point as the ``mamr-cosim`` console script.

:func:`mamr_cosim.cli.console_main` runs the command and ends the process with ``os._exit`` once
its output is flushed (pythonfmu's never-unloaded C++ library can abort a Python host at exit).
"""

from . import console_main

console_main()
