"""A drive force that does not move the robot: a stall, and what it says.

A healthy drive always moves the robot while a brake is off (a free wheel rolls, so the
robot can at least pivot). At rest under a drive force is therefore either the drive dead,
or, with one brake commanded on, the other brake stuck on (both hold it). The brake
patterns it stalled under tell them apart: with both brakes off, or under Brake 1 alone
and under Brake 2 alone in turn, a single stuck brake cannot hold it (the drive is dead);
under one pattern only, both stay suspect until the drive moves the robot with the other
brake alone (that brake is free: the one suspected stuck is the first's partner) or
``resolve_time`` passes (concluded ``drive_off``, revisable).
"""

from .monitor_rules import B1_ON, B2_ON, DRIVE_OFF

#: rounding allowance on times compared with window lengths [s]
_EPS = 1e-9


def drive_dead(patterns):
    """Whether stalls under these brake patterns rule out a stuck brake: the drive is dead.

    Parameters
    ----------
    patterns : set
        Brake patterns (0 both off, 1 Brake 1 on, 2 Brake 2 on) the robot stalled under.
    """
    return 0 in patterns or patterns >= {1, 2}


def suspects_of(patterns):
    """The codes a stall under one brake at a time leaves open: ``drive_off`` and the other brake on.

    Parameters
    ----------
    patterns : set
        Single-brake patterns the robot stalled under.
    """
    return (DRIVE_OFF,) + tuple(B2_ON if q == 1 else B1_ON for q in sorted(patterns))


class StallRule:
    """Concludes what a stall means from the brake patterns it happened under.

    Parameters
    ----------
    params : MonitorParams
        ``stall_persist``, ``settle``, ``window`` and ``resolve_time``.

    Attributes
    ----------
    since : float or None
        When the current unbroken stall evidence began [s].
    stall : float or None
        When the (first) stall counted [s].
    patterns : set
        Brake patterns held long enough under which it stalled.
    moved : set
        Single-brake patterns under which the drive moved the robot since.
    run_pattern, run_start : int or None, float
        The brake pattern held under a drive force now, and since when [s].
    text : str
        The latest stall evidence.
    """

    def __init__(self, params):
        self.params = params
        self.since = None
        self.stall = None
        self.patterns = set()
        self.moved = set()
        self.run_pattern, self.run_start = None, 0.0
        self.text = ""

    def observe(self, t, obs):
        """Track the pattern held under the drive, and whether the drive moves the robot.

        Parameters
        ----------
        t : float
            Time [s].
        obs : Observation
            What a step with a full command window shows (its motion seen when it is pushing).
        """
        pattern = obs.pattern
        if obs.pushing and pattern in (1, 2) and obs.moving:
            self.moved.add(pattern)
        run = pattern if obs.pushing else None
        if run != self.run_pattern:
            self.run_pattern, self.run_start = run, t

    def update(self, t, stall, verdict):
        """Count a persisting stall's pattern, then conclude, suspect or resolve.

        Parameters
        ----------
        t : float
            Time [s].
        stall : tuple or None
            This step's ``(pattern, text)`` stall evidence, if any.
        verdict : Verdict
            Where the conclusion and the suspects go.
        """
        p = self.params
        if stall is None:
            self.since = None
        else:
            if self.since is None:
                self.since = t
            if t - self.since < p.stall_persist - _EPS:
                return
            if self.stall is None:
                self.stall = t
                self.patterns = set()
                self.moved = set()
            run = self.run_pattern
            if run is not None and t - self.run_start >= p.settle + p.window - _EPS:
                self.patterns.add(run)
            text = stall[1]
            if drive_dead(self.patterns):
                verdict.conclude(DRIVE_OFF, t, text + "; a single stuck brake cannot hold it")
                return
            verdict.suspects = suspects_of(self.patterns)
            self.text = text
        if self.stall is not None:
            self._resolve(t, verdict)

    def _resolve(self, t, verdict):
        """With brake j commanded (i off) the drive is dead or brake i stuck on; the drive moving
        the robot with brake i alone clears the drive."""
        p = self.params
        for pat in self.moved:
            if pat not in self.patterns and self.patterns:
                code = B1_ON if pat == 1 else B2_ON
                verdict.conclude(code, t, self.text + f"; moves with brake {pat} alone")
                return
        if t - self.stall >= p.resolve_time - _EPS and not verdict.revisable:
            text = self.text + f"; unresolved for {p.resolve_time:g} s"
            verdict.conclude(DRIVE_OFF, t, text, revisable=True)
