"""The clock of the HIL host side: the wall clock, or a simulated one for tests.

The serial adapter and its link read the time and wait for frames only through a
clock object: ``now()`` [s] and ``wait(cond, until)`` (wait on the held condition
``cond`` until notified or until the clock reads ``until``).

:class:`WallClock` is ``time.perf_counter`` and ``Condition.wait`` with a timeout; the
link reads its port from a thread.  :class:`SimulatedClock` moves only when the code
under test waits (or the test calls :meth:`SimulatedClock.advance`, a host that is
busy), jumping to the next instant something happens: an *agent* (e.g. the simulated
device of :mod:`mamr_cosim.hil.sim`) has an event, or the waiter's ``until``.  At each
instant it runs the agents that are due and then the registered readers (the link's
port poll), so a whole HIL session runs in one thread, deterministically, at exact
simulated times.
"""

import time


class WallClock:
    """Real time: ``time.perf_counter`` and timed waits on the condition."""

    #: the link reads its port from a thread of its own
    realtime = True
    now = staticmethod(time.perf_counter)

    def wait(self, cond, until):
        """Wait on ``cond`` (held by the caller) until notified or ``now() >= until``."""
        left = until - time.perf_counter()
        if left > 0:
            cond.wait(left)


#: the one wall clock every real run uses
WALL_CLOCK = WallClock()

#: most agent runs at one simulated instant before the clock calls it a livelock
_MAX_RUNS_PER_INSTANT = 10_000
#: events closer than this are one instant [s] (host times are sums of floats, device times whole us)
RESOLUTION = 1e-9
#: waits in a row that neither move the clock nor bring bytes before the clock calls it a spin
_MAX_IDLE_WAITS = 10_000


class SimulatedClock:
    """Deterministic time for tests: it advances only when the code waits.

    Parameters
    ----------
    start : float
        The time the clock reads at first [s].

    Notes
    -----
    An agent is an object with ``next_event()`` (the simulated time of its next action,
    or None) and ``run(now)`` (act at ``now``; called when its event is due).  A reader
    is a callable returning True when it took bytes (the link's port poll).  A
    :meth:`wait` first lets the agents and readers act at the current instant and
    returns at once if a reader took bytes (a notify); otherwise it moves the clock to
    the earlier of ``until`` and the next agent event, lets them act there and returns.
    The caller re-checks its condition, as with any ``Condition.wait``.
    """

    #: nothing runs in a thread: the clock calls the readers at each instant
    realtime = False

    def __init__(self, start=0.0):
        self.t = float(start)
        self.agents = []
        self.readers = []
        self.waits = 0
        self._idle = 0

    def now(self):
        """The simulated time [s]."""
        return self.t

    def add(self, agent):
        """Let ``agent`` act at its events; returns it."""
        self.agents.append(agent)
        return agent

    def add_reader(self, reader):
        """Call ``reader()`` at every instant the clock stops at (after the agents)."""
        self.readers.append(reader)

    def _next_event(self):
        times = [t for t in (a.next_event() for a in self.agents) if t is not None]
        return min(times) if times else None

    def _settle(self):
        """Run whatever is due at the current instant; True when a reader took bytes."""
        for _ in range(_MAX_RUNS_PER_INSTANT):
            ran = False
            for a in self.agents:
                t = a.next_event()
                if t is not None and t <= self.t + RESOLUTION:
                    a.run(self.t)
                    ran = True
            if not ran:
                break
        else:
            raise RuntimeError(f"simulated clock: agents still due after {_MAX_RUNS_PER_INSTANT} runs "
                               f"at t={self.t!r} (an agent whose event does not move)")
        got = False
        for r in self.readers:
            got = r() or got
        return got

    def wait(self, cond, until):
        """Let the simulated world run up to ``until`` or to the next thing that happens.

        ``cond`` is held by the caller and stays held (the readers take it again, it is
        reentrant); nothing else runs meanwhile.
        """
        self.waits += 1
        if self._settle():
            self._idle = 0
            return
        if until <= self.t:
            # on the wall clock this returns at once too, but real time moves on; here it never would
            self._idle += 1
            if self._idle > _MAX_IDLE_WAITS:
                raise RuntimeError(f"simulated clock: {_MAX_IDLE_WAITS} waits in a row with a deadline in "
                                   f"the past at t={self.t!r} (the code under test spins)")
            return
        self._idle = 0
        nxt = self._next_event()
        self.t = until if nxt is None or nxt >= until - RESOLUTION else max(self.t, nxt)
        self._settle()

    def advance(self, seconds):
        """The code under test is busy for ``seconds``: the world runs on meanwhile."""
        end = self.t + seconds
        while True:
            self._settle()
            nxt = self._next_event()
            if nxt is None or nxt > end + RESOLUTION:
                break
            self.t = max(self.t, nxt)
        self.t = end
        self._settle()
