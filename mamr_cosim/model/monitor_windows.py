"""The fault monitor's windows: the commands it judges, the poses and the rate estimates.

Each window keeps what its rules read as running aggregates updated at every step, not
recomputed by a scan: the extremes of the drive command and the set of brake patterns over
the command window (monotonic queues and counts, exact), the sums of the least-squares line
over the pose window (running sums, rebuilt once per window) and the oldest rate estimate of
the acceleration span. Times must increase from one update to the next.
"""

import math
from collections import deque

#: rounding allowance on times compared with window lengths [s]
EPS = 1e-9
#: the set of brake patterns whose bits are set in a mask (bit q: pattern q held)
PATTERN_SETS = tuple(frozenset(q for q in range(4) if mask >> q & 1) for mask in range(16))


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
        self.clear()

    def clear(self):
        """Forget every command."""
        self._entries = deque()     # (t, F, pattern)
        self._pushed = 0            # commands pushed so far (the sequence number of the next)
        self._lo = deque()          # (seq, F): increasing F, the front the least (oldest of ties)
        self._hi = deque()          # (seq, F): decreasing F, the front the largest
        self._small = deque()       # (seq, |F|): increasing, the front the least magnitude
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
        entries.append((t, F, pattern))
        q = self._lo
        while q and q[-1][1] > F:
            q.pop()
        q.append((seq, F))
        q = self._hi
        while q and q[-1][1] < F:
            q.pop()
        q.append((seq, F))
        a = abs(F)
        q = self._small
        while q and q[-1][1] > a:
            q.pop()
        q.append((seq, a))
        counts = self._counts
        if not counts[pattern]:
            self.mask |= 1 << pattern
        counts[pattern] += 1
        cutoff = t - self.span - EPS
        while len(entries) > 2 and entries[1][0] <= cutoff:
            self._drop()

    def _drop(self):
        head = self._pushed - len(self._entries)
        _, _, pattern = self._entries.popleft()
        counts = self._counts
        counts[pattern] -= 1
        if not counts[pattern]:
            self.mask &= ~(1 << pattern)
        lo, hi, small = self._lo, self._hi, self._small
        if lo[0][0] == head:
            lo.popleft()
        if hi[0][0] == head:
            hi.popleft()
        if small[0][0] == head:
            small.popleft()

    def statistics(self):
        """``(pattern, patterns, lo, hi, small)``: :attr:`pattern`, :attr:`patterns`, :attr:`lo`,
        :attr:`hi` and :attr:`small` in one call (the monitor reads them at every step)."""
        mask, last = self.mask, self._entries[-1][2]
        return (last if mask == 1 << last else None, PATTERN_SETS[mask], self._lo[0][1], self._hi[0][1],
                self._small[0][1])

    def covers(self, t):
        """Whether the commands held reach back over the whole span before ``t``.

        Parameters
        ----------
        t : float
            The current time [s].
        """
        return bool(self._entries) and self._entries[0][0] <= t - self.span + EPS

    @property
    def lo(self):
        """Least drive command held [N]."""
        return self._lo[0][1]

    @property
    def hi(self):
        """Largest drive command held [N]."""
        return self._hi[0][1]

    @property
    def small(self):
        """Least magnitude of the drive commands held [N]."""
        return self._small[0][1]

    @property
    def patterns(self):
        """The set of brake patterns held (a frozenset)."""
        return PATTERN_SETS[self.mask]

    @property
    def pattern(self):
        """The brake pattern if one held throughout, else None."""
        last = self._entries[-1][2]
        return last if self.mask == 1 << last else None

    def mean(self):
        """Mean drive command held [N] (summed oldest first)."""
        total = 0.0
        for _, F, _ in self._entries:
            total += F
        return total / len(self._entries)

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
        least = math.inf
        for tk, F, _ in reversed(self._entries):
            if tk < t - span - EPS:
                break
            least = min(least, sign * F)
        return least

    def get_state(self):
        """The commands held, oldest first, as lists ``[t, F, pattern]``."""
        return [list(e) for e in self._entries]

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
        self.clear()

    def clear(self):
        """Forget every pose."""
        self._poses = deque()       # (t, x, y, theta unwrapped)
        self.theta = None           # unwrapped heading of the last pose [rad]
        self.theta_raw = 0.0        # that pose's heading as measured [rad]
        self._ref = None            # (t, x, y, theta) the sums are taken from
        self._store(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)   # St, Sx, Sy, Sth, Stt, Stx, Sty, Stth
        self._left = 0              # poses that left since the last rebuild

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
        poses.append((t, x, y, th))
        if self._ref is None:
            self._ref = (t, x, y, th)
        rt, rx, ry, rth = self._ref
        St, Sx, Sy, Sth = self._St, self._Sx, self._Sy, self._Sth
        Stt, Stx, Sty, Stth = self._Stt, self._Stx, self._Sty, self._Stth
        tau, xi, eta, phi = t - rt, x - rx, y - ry, th - rth
        St += tau
        Sx += xi
        Sy += eta
        Sth += phi
        Stt += tau * tau
        Stx += tau * xi
        Sty += tau * eta
        Stth += tau * phi
        cutoff = t - self.window - EPS
        while poses and poses[0][0] < cutoff:
            tk, xk, yk, thk = poses.popleft()
            tau, xi, eta, phi = tk - rt, xk - rx, yk - ry, thk - rth
            St -= tau
            Sx -= xi
            Sy -= eta
            Sth -= phi
            Stt -= tau * tau
            Stx -= tau * xi
            Sty -= tau * eta
            Stth -= tau * phi
            self._left += 1
        self._St, self._Sx, self._Sy, self._Sth = St, Sx, Sy, Sth
        self._Stt, self._Stx, self._Sty, self._Stth = Stt, Stx, Sty, Stth
        if self._left >= len(poses):
            self._rebuild()

    def _rebuild(self):
        """The sums afresh from the poses held, taken from the oldest."""
        poses = self._poses
        self._left = 0
        if not poses:
            self._ref = None
            self._store(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            return
        self._ref = rt, rx, ry, rth = poses[0]
        St = Sx = Sy = Sth = Stt = Stx = Sty = Stth = 0.0
        for tk, xk, yk, thk in poses:
            tau, xi, eta, phi = tk - rt, xk - rx, yk - ry, thk - rth
            St += tau
            Sx += xi
            Sy += eta
            Sth += phi
            Stt += tau * tau
            Stx += tau * xi
            Sty += tau * eta
            Stth += tau * phi
        self._store(St, Sx, Sy, Sth, Stt, Stx, Sty, Stth)

    def _store(self, St, Sx, Sy, Sth, Stt, Stx, Sty, Stth):
        """Keep the eight sums (fields, not a tuple: C doubles in the compiled build)."""
        self._St, self._Sx, self._Sy, self._Sth = St, Sx, Sy, Sth
        self._Stt, self._Stx, self._Sty, self._Stth = Stt, Stx, Sty, Stth

    def rates(self):
        """Forward speed and yaw rate of the least-squares line over the window.

        Returns
        -------
        tuple or None
            ``(u, omega)`` [m/s, rad/s]; None while the poses span less than the window.
        """
        poses = self._poses
        n = len(poses)
        if n < 3:
            return None
        if poses[-1][0] - poses[0][0] < self.window - 0.5 * (poses[1][0] - poses[0][0]) - EPS:
            return None
        St, Sx, Sy, Sth = self._St, self._Sx, self._Sy, self._Sth
        Stt, Stx, Sty, Stth = self._Stt, self._Stx, self._Sty, self._Stth
        tm = St / n
        stt = Stt - St * tm
        if stt <= 0.0:
            return None
        vx, vy, om = (Stx - tm * Sx) / stt, (Sty - tm * Sy) / stt, (Stth - tm * Sth) / stt
        thm = self._ref[3] + Sth / n
        return vx * math.cos(thm) + vy * math.sin(thm), om

    def get_state(self):
        """The window as plain values: the poses, the heading, and the running sums as they are."""
        return {"poses": [list(q) for q in self._poses], "theta": self.theta, "theta_raw": self.theta_raw,
                "ref": None if self._ref is None else list(self._ref),
                "sums": [self._St, self._Sx, self._Sy, self._Sth, self._Stt, self._Stx, self._Sty,
                         self._Stth],
                "left": self._left}

    def set_state(self, state):
        """Restore a dict from :meth:`get_state`.

        Parameters
        ----------
        state : dict
            As :meth:`get_state` gave it.
        """
        self._poses = deque(tuple(q) for q in state["poses"])
        self.theta, self.theta_raw = state["theta"], state["theta_raw"]
        self._ref = None if state["ref"] is None else tuple(state["ref"])
        S = state["sums"]
        self._store(S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7])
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
        self._estimates = deque()   # (t, u, omega)

    def clear(self):
        """Forget every estimate."""
        self._estimates = deque()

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
        est.append((t, u, omega))
        while len(est) > 2 and est[1][0] <= t - self.span - EPS:
            est.popleft()
        return est[-1][0] - est[0][0] >= self.span - EPS

    @property
    def oldest(self):
        """``(t, u, omega)`` of the oldest estimate held."""
        return self._estimates[0]

    def get_state(self):
        """The estimates held, oldest first, as lists ``[t, u, omega]``."""
        return [list(q) for q in self._estimates]

    def set_state(self, estimates):
        """Hold the estimates of :meth:`get_state`.

        Parameters
        ----------
        estimates : list
            ``[t, u, omega]`` oldest first.
        """
        self._estimates = deque(tuple(q) for q in estimates)
