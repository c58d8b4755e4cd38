"""The fault monitor's windows: the commands it judges, the poses and the rate estimates.

Each window keeps what its rules read as running aggregates updated at every step, not
recomputed by a scan: the extremes of the drive command and the set of brake patterns over
the command window (monotonic queues and counts, exact), the sums of the least-squares line
over the pose window (running sums, rebuilt once per window) and the oldest rate estimate of
the acceleration span. Times must increase from one update to the next.

Every queue is a :class:`Fifo`: rows of four numbers in a ring of C doubles (an
``array('d')``, typed as a memory view in the compiled build) that doubles when full, so
that a push or a drop neither allocates a tuple nor boxes a number.
"""

import math
from array import array

#: rounding allowance on times compared with window lengths [s]
EPS = 1e-9
#: the set of brake patterns whose bits are set in a mask (bit q: pattern q held)
PATTERN_SETS = tuple(frozenset(q for q in range(4) if mask >> q & 1) for mask in range(16))
#: numbers per row of a :class:`Fifo`
_WIDTH = 4
#: rows a :class:`Fifo` holds before it first grows (a power of two, as every capacity)
_FIRST_CAPACITY = 64


class Fifo:
    """Rows of :data:`_WIDTH` numbers, first in first out (the windows' queues).

    Rows are pushed at the back and dropped at either end; :meth:`at` reads row ``i``
    counted from the oldest. The rows live in a ring whose capacity is a power of two and
    doubles when it is full.

    Attributes
    ----------
    count : int
        Rows held.
    """

    def __init__(self):
        self.clear()

    def clear(self):
        """Forget every row."""
        self._data = array("d", bytes(8 * _WIDTH * _FIRST_CAPACITY))
        self._mask = _FIRST_CAPACITY - 1
        self._head = 0
        self.count = 0

    def push(self, a, b, c, d):
        """Append the row ``(a, b, c, d)`` at the back."""
        if self.count > self._mask:
            self._grow()
        k = _WIDTH * ((self._head + self.count) & self._mask)
        data = self._data
        data[k] = a
        data[k + 1] = b
        data[k + 2] = c
        data[k + 3] = d
        self.count += 1

    def _grow(self):
        """Twice the capacity, the rows unrolled from the oldest."""
        rows = self.count
        old = self._data
        first = _WIDTH * self._head
        data = array("d", bytes(8 * _WIDTH * 2 * rows))
        data[:_WIDTH * rows - first] = old[first:]
        data[_WIDTH * rows - first:_WIDTH * rows] = old[:first]
        self._data = data
        self._mask = 2 * rows - 1
        self._head = 0

    def pop(self):
        """Drop the newest row."""
        self.count -= 1

    def popleft(self):
        """Drop the oldest row."""
        self._head = (self._head + 1) & self._mask
        self.count -= 1

    def at(self, i, j):
        """Number ``j`` of row ``i`` (0: the oldest)."""
        return self._data[_WIDTH * ((self._head + i) & self._mask) + j]

    def first(self, j):
        """Number ``j`` of the oldest row."""
        return self._data[_WIDTH * self._head + j]

    def last(self, j):
        """Number ``j`` of the newest row."""
        return self._data[_WIDTH * ((self._head + self.count - 1) & self._mask) + j]

    def rows(self, width=_WIDTH):
        """The rows held, oldest first, as lists of their first ``width`` numbers."""
        return [[self.at(i, j) for j in range(width)] for i in range(self.count)]


class CommandWindow:
    """The commands over the span the velocity windows and settling cover.

    It holds every command since ``t - span`` and the one before them (the proof that the
    history covers the span); its statistics are those of all it holds.

    Parameters
    ----------
    span : float
        Length of the window [s].
    """

    def __init__(self, span):
        self.span = span
        self._entries = Fifo()      # (t, F, pattern)
        self._lo = Fifo()           # (seq, F): increasing F, the front the least (oldest of ties)
        self._hi = Fifo()           # (seq, F): decreasing F, the front the largest
        self._small = Fifo()        # (seq, |F|): increasing, the front the least magnitude
        self.clear()

    def clear(self):
        """Forget every command."""
        for q in (self._entries, self._lo, self._hi, self._small):
            q.clear()
        self._pushed = 0            # commands pushed so far (the sequence number of the next)
        self._counts = [0, 0, 0, 0]  # commands held per brake pattern
        self.mask = 0               # bit q set while pattern q is held

    def push(self, t, F, pattern):
        """Add the command for the step starting at ``t`` and drop those the span no longer needs.

        Parameters
        ----------
        t : float
            Time of the step [s].
        F : float
            Drive force command [N].
        pattern : int
            Brake pattern (bit 0 Brake 1, bit 1 Brake 2).
        """
        seq = self._pushed
        self._pushed = seq + 1
        entries = self._entries
        entries.push(t, F, pattern, 0.0)
        q = self._lo
        while q.count and q.last(1) > F:
            q.pop()
        q.push(seq, F, 0.0, 0.0)
        q = self._hi
        while q.count and q.last(1) < F:
            q.pop()
        q.push(seq, F, 0.0, 0.0)
        a = abs(F)
        q = self._small
        while q.count and q.last(1) > a:
            q.pop()
        q.push(seq, a, 0.0, 0.0)
        counts = self._counts
        if not counts[pattern]:
            self.mask |= 1 << pattern
        counts[pattern] += 1
        cutoff = t - self.span - EPS
        while entries.count > 2 and entries.at(1, 0) <= cutoff:
            self._drop()

    def _drop(self):
        entries = self._entries
        head = self._pushed - entries.count
        pattern = int(entries.first(2))
        entries.popleft()
        counts = self._counts
        counts[pattern] -= 1
        if not counts[pattern]:
            self.mask &= ~(1 << pattern)
        if self._lo.first(0) == head:
            self._lo.popleft()
        if self._hi.first(0) == head:
            self._hi.popleft()
        if self._small.first(0) == head:
            self._small.popleft()

    def statistics(self):
        """``(pattern, patterns, lo, hi, small)``: :attr:`pattern`, :attr:`patterns`, :attr:`lo`,
        :attr:`hi` and :attr:`small` in one call (the monitor reads them at every step)."""
        mask, last = self.mask, int(self._entries.last(2))
        return (last if mask == 1 << last else None, PATTERN_SETS[mask], self._lo.first(1), self._hi.first(1),
                self._small.first(1))

    def covers(self, t):
        """Whether the commands held reach back over the whole span before ``t``.

        Parameters
        ----------
        t : float
            The current time [s].
        """
        return self._entries.count > 0 and self._entries.first(0) <= t - self.span + EPS

    @property
    def lo(self):
        """Least drive command held [N]."""
        return self._lo.first(1)

    @property
    def hi(self):
        """Largest drive command held [N]."""
        return self._hi.first(1)

    @property
    def small(self):
        """Least magnitude of the drive commands held [N]."""
        return self._small.first(1)

    @property
    def patterns(self):
        """The set of brake patterns held (a frozenset)."""
        return PATTERN_SETS[self.mask]

    @property
    def pattern(self):
        """The brake pattern if one held throughout, else None."""
        last = int(self._entries.last(2))
        return last if self.mask == 1 << last else None

    def mean(self):
        """Mean drive command held [N] (summed oldest first)."""
        entries = self._entries
        total = 0.0
        for i in range(entries.count):
            total += entries.at(i, 1)
        return total / entries.count

    def recent_least(self, t, sign, span):
        """Smallest drive command along ``sign`` over the last ``span`` before ``t`` [N].

        Parameters
        ----------
        t : float
            The current time [s].
        sign : float
            +1 or -1: the direction the command is measured along.
        span : float
            How far back [s].
        """
        entries = self._entries
        least = math.inf
        for i in range(entries.count - 1, -1, -1):
            if entries.at(i, 0) < t - span - EPS:
                break
            least = min(least, sign * entries.at(i, 1))
        return least

    def get_state(self):
        """The commands held, oldest first, as lists ``[t, F, pattern]``."""
        return [[t, F, int(pattern)] for t, F, pattern in self._entries.rows(3)]

    def set_state(self, entries):
        """Hold the commands of :meth:`get_state` (the statistics rebuilt from them).

        Parameters
        ----------
        entries : list
            ``[t, F, pattern]`` oldest first.
        """
        self.clear()
        for t, F, pattern in entries:
            self.push(t, F, pattern)


class PoseWindow:
    """The poses of the last ``window`` seconds (heading unwrapped) and their least-squares rates.

    The sums of the least-squares line (of the times and the pose coordinates and their
    products, taken from the oldest pose held at the last rebuild) are running sums: each pose
    is added as it comes and subtracted as it leaves, and they are rebuilt from the poses held
    once as many poses have left as the window holds (which bounds the rounding they gather
    and keeps the reference near the window), so an update costs O(1).

    Parameters
    ----------
    window : float
        Length of the least-squares window [s].
    """

    def __init__(self, window):
        self.window = window
        self._poses = Fifo()        # (t, x, y, theta unwrapped)
        self._sums = array("d", bytes(8 * 8))
        self.clear()

    def clear(self):
        """Forget every pose."""
        self._poses.clear()
        self.theta = None           # unwrapped heading of the last pose [rad]
        self.theta_raw = 0.0        # that pose's heading as measured [rad]
        self._has_ref = False       # whether the sums have a reference pose
        self._rt = self._rx = self._ry = self._rth = 0.0    # (t, x, y, theta) the sums are taken from
        self._set_sums((0.0,) * 8)  # St, Sx, Sy, Sth, Stt, Stx, Sty, Stth of the shifted poses
        self._left = 0              # poses that left since the last rebuild

    def _set_sums(self, values):
        sums = self._sums
        for k in range(8):
            sums[k] = values[k]

    def add(self, t, x, y, theta):
        """Add a measured pose and drop those older than the window.

        Parameters
        ----------
        t : float
            Time of the pose [s].
        x, y, theta : float
            Measured pose [m, m, rad].
        """
        if self.theta is None:
            th = theta
        else:
            d = theta - self.theta_raw
            d = math.atan2(math.sin(d), math.cos(d))
            th = self.theta + d
        self.theta, self.theta_raw = th, theta
        poses = self._poses
        poses.push(t, x, y, th)
        if not self._has_ref:
            self._has_ref = True
            self._rt, self._rx, self._ry, self._rth = t, x, y, th
        self._accumulate(t, x, y, th, 1.0)
        cutoff = t - self.window - EPS
        while poses.count and poses.first(0) < cutoff:
            self._accumulate(poses.first(0), poses.first(1), poses.first(2), poses.first(3), -1.0)
            poses.popleft()
            self._left += 1
        if self._left >= poses.count:
            self._rebuild()

    def _accumulate(self, tk, xk, yk, thk, way):
        """Add (``way`` +1) or subtract (-1) one pose's terms to the sums."""
        tau, xi, eta, phi = tk - self._rt, xk - self._rx, yk - self._ry, thk - self._rth
        s = self._sums
        if way > 0.0:
            s[0] += tau
            s[1] += xi
            s[2] += eta
            s[3] += phi
            s[4] += tau * tau
            s[5] += tau * xi
            s[6] += tau * eta
            s[7] += tau * phi
        else:
            s[0] -= tau
            s[1] -= xi
            s[2] -= eta
            s[3] -= phi
            s[4] -= tau * tau
            s[5] -= tau * xi
            s[6] -= tau * eta
            s[7] -= tau * phi

    def _rebuild(self):
        """The sums afresh from the poses held, taken from the oldest."""
        poses = self._poses
        self._left = 0
        self._set_sums((0.0,) * 8)
        if not poses.count:
            self._has_ref = False
            self._rt = self._rx = self._ry = self._rth = 0.0
            return
        self._has_ref = True
        self._rt, self._rx = poses.first(0), poses.first(1)
        self._ry, self._rth = poses.first(2), poses.first(3)
        for i in range(poses.count):
            self._accumulate(poses.at(i, 0), poses.at(i, 1), poses.at(i, 2), poses.at(i, 3), 1.0)

    def rates(self):
        """Forward speed and yaw rate of the least-squares line over the window.

        Returns
        -------
        tuple or None
            ``(u, omega)`` [m/s, rad/s]; None while the poses span less than the window.
        """
        poses = self._poses
        n = poses.count
        if n < 3:
            return None
        t0 = poses.first(0)
        if poses.last(0) - t0 < self.window - 0.5 * (poses.at(1, 0) - t0) - EPS:
            return None
        s = self._sums
        St, Sx, Sy, Sth, Stt, Stx, Sty, Stth = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]
        tm = St / n
        stt = Stt - St * tm
        if stt <= 0.0:
            return None
        vx, vy, om = (Stx - tm * Sx) / stt, (Sty - tm * Sy) / stt, (Stth - tm * Sth) / stt
        thm = self._rth + Sth / n
        return vx * math.cos(thm) + vy * math.sin(thm), om

    def get_state(self):
        """The window as plain values: the poses, the heading, and the running sums as they are."""
        return {"poses": self._poses.rows(), "theta": self.theta, "theta_raw": self.theta_raw,
                "ref": [self._rt, self._rx, self._ry, self._rth] if self._has_ref else None,
                "sums": list(self._sums), "left": self._left}

    def set_state(self, state):
        """Restore a dict from :meth:`get_state`.

        Parameters
        ----------
        state : dict
            As :meth:`get_state` gave it.
        """
        self._poses.clear()
        for t, x, y, th in state["poses"]:
            self._poses.push(t, x, y, th)
        self.theta, self.theta_raw = state["theta"], state["theta_raw"]
        ref = state["ref"]
        self._has_ref = ref is not None
        self._rt, self._rx, self._ry, self._rth = (0.0,) * 4 if ref is None else ref
        self._set_sums(state["sums"])
        self._left = state["left"]


class RateHistory:
    """The rate estimates since ``t - span`` and the one before: that one is the acceleration's start.

    Parameters
    ----------
    span : float
        Time between the two estimates whose difference is the acceleration [s].
    """

    def __init__(self, span):
        self.span = span
        self._estimates = Fifo()    # (t, u, omega)

    def clear(self):
        """Forget every estimate."""
        self._estimates.clear()

    def push(self, t, u, omega):
        """Add an estimate; return whether the history now spans ``span``.

        Parameters
        ----------
        t : float
            Time of the estimate [s].
        u, omega : float
            Forward speed [m/s] and yaw rate [rad/s].
        """
        est = self._estimates
        est.push(t, u, omega, 0.0)
        while est.count > 2 and est.at(1, 0) <= t - self.span - EPS:
            est.popleft()
        return est.last(0) - est.first(0) >= self.span - EPS

    @property
    def oldest(self):
        """``(t, u, omega)`` of the oldest estimate held."""
        est = self._estimates
        return est.first(0), est.first(1), est.first(2)

    def get_state(self):
        """The estimates held, oldest first, as lists ``[t, u, omega]``."""
        return self._estimates.rows(3)

    def set_state(self, estimates):
        """Hold the estimates of :meth:`get_state`.

        Parameters
        ----------
        estimates : list
            ``[t, u, omega]`` oldest first.
        """
        self._estimates.clear()
        for t, u, omega in estimates:
            self._estimates.push(t, u, omega, 0.0)
