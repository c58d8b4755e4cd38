"""A logged run as the fit replays it: breakpoints, the command held on each interval, the measured poses."""

import math
from dataclasses import dataclass, field

from ..errors import ConfigError


@dataclass
class LoggedRun:
    """One logged run, as the fit replays it.

    Attributes
    ----------
    name : str
        Name shown in reports (the run folder or CSV file).
    t : list of float
        Breakpoints t_0 < t_1 < ... [s]; the commands are constant between two.
    F_d, brake_1, brake_2 : list
        Command on [t[i], t[i+1]) (one fewer than breakpoints).
    sample_at : list of int
        For each measured pose, the breakpoint it was measured at.
    pose : list of tuple
        Measured (x, y, theta) [m, m, rad].
    params : dict
        Plant parameters the run's system set (a run folder's system.json), for reference.
    source : str
        What was read.
    lead : float
        How long before each logged time the pose was sampled [s].
    timing : str
        ``"grid"`` (the master's communication points) or ``"device"`` (the robot's clock,
        from a HIL frame log).
    """

    name: str
    t: list
    F_d: list
    brake_1: list
    brake_2: list
    sample_at: list
    pose: list
    params: dict = field(default_factory=dict)
    source: str = ""
    lead: float = 0.0
    timing: str = "grid"

    @property
    def sample_times(self):
        """Times of the measured poses [s]."""
        return [self.t[i] for i in self.sample_at]

    @property
    def duration(self):
        """Time from the first to the last measured pose [s]."""
        return self.t[self.sample_at[-1]] - self.t[self.sample_at[0]]


def build_run(name, source, times, cmd, poses, lead, params):
    """A LoggedRun from grid times, the command in force after each time, and the poses at each time.

    ``cmd[k]`` holds on [times[k], times[k+1]); pose k was sampled at times[k] - lead
    (k >= 1; the first pose is the start, at rest).  A run that stopped on an error may end
    in rows without a pose: it is cut there.

    Parameters
    ----------
    name : str
        The run's name in reports.
    source : str
        What was read (for messages).
    times : sequence of float
        The logged times [s], increasing.
    cmd : sequence of tuple
        (F_d, brake_1, brake_2) in force from each time on.
    poses : sequence of tuple
        (x, y, theta) logged at each time.
    lead : float
        Each pose after the first was sampled this long before its time [s] (at most half
        the shortest interval).
    params : dict
        Plant parameters recorded with the run.

    Returns
    -------
    LoggedRun

    Raises
    ------
    ConfigError
        Fewer than 3 poses, a time that does not increase or a command that is not a number.
    """
    n = len(times)
    n = next((k for k in range(n) if not all(math.isfinite(v) for v in poses[k])), n)
    if n < 3:
        raise ConfigError(f"'{source}' holds fewer than 3 poses; nothing to fit")
    times = times[:n]
    for k in range(1, n):
        if not times[k] > times[k - 1]:
            raise ConfigError(f"'{source}': time does not increase at row {k + 1} ({times[k]!r})")
    for k in range(n - 1):
        if not all(math.isfinite(v) for v in cmd[k]):
            raise ConfigError(f"'{source}': command at t={times[k]:g} s is not a number")
    lead = max(0.0, min(lead, 0.5 * min(times[k + 1] - times[k] for k in range(n - 1))))
    t, F, b1, b2, sample_at = [times[0]], [], [], [], [0]
    for k in range(1, n):
        c = cmd[k - 1]
        if lead > 0.0:
            t.append(times[k] - lead)
            F.append(c[0])
            b1.append(bool(c[1]))
            b2.append(bool(c[2]))
            sample_at.append(len(t) - 1)
        t.append(times[k])
        F.append(c[0])
        b1.append(bool(c[1]))
        b2.append(bool(c[2]))
        if lead == 0.0:
            sample_at.append(len(t) - 1)
    pose = [tuple(poses[k]) for k in range(n)]
    return LoggedRun(name, t, F, b1, b2, sample_at, pose, params, source, lead)
