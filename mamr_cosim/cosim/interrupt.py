"""Ctrl-C that never lands inside an FMU.

A SIGINT raised as ``KeyboardInterrupt`` while an FMU's Python code runs is caught by
the FMU (pythonfmu reports it as ``fmi2Fatal``), so a run would end as a failed FMU.
:func:`deferred` installs a handler that only notes the first Ctrl-C; the execution
loop checks the note between steps (:func:`check`) and raises ``KeyboardInterrupt``
there, outside every unit.  A second Ctrl-C raises at once.
"""

import contextlib
import signal

_pending = [False]
#: the note itself (a one-item list): a loop may test ``pending[0]`` before it calls :func:`check`
pending = _pending


def _note(signum, frame):
    if _pending[0]:
        raise KeyboardInterrupt
    _pending[0] = True


def check():
    """Raise ``KeyboardInterrupt`` when a Ctrl-C was noted (and forget it)."""
    if _pending[0]:
        _pending[0] = False
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred():
    """Within the block, the first Ctrl-C is noted for :func:`check` instead of raised."""
    try:
        if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
            # started with Ctrl-C ignored (``nohup cmd &``, a background job of a script): keep it so
            raise ValueError
        previous = signal.signal(signal.SIGINT, _note)
    except ValueError:            # not the main thread, or ignored: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        pending, _pending[0] = _pending[0], False
        if pending:
            raise KeyboardInterrupt
