"""Yielding to moving obstacles: stop on both brakes before a contact, wait, plan the leg again.

The supervisor's rule for the moving obstacles the controller is given (its ``obstacles``
parameter, :data:`~mamr_cosim.model.params.OBSTACLES`; fixed ones are the planner's, who put
the via points around them before the robot moved).  While the robot runs a leg,
:func:`swept_clearance <mamr_cosim.model.obstacles.swept_clearance>` predicts its footprint
over :data:`HORIZON` at the estimated twist against every mover where it will be; a
predicted clearance below :data:`MARGIN` halts the robot on both brakes (``RECOVER``).  It
then waits there until the way is clear: every mover at least :data:`CLEAR` away and not
coming closer over :data:`CLEAR_HORIZON`; then it plans the leg again from where it stands.  A wait
longer than :data:`WAIT_LIMIT` gives up with :data:`BLOCKED`.
"""

from .obstacles import min_clearance, swept_clearance
from .phases import RUNNING, Event, Phase

__all__ = ["BLOCKED", "CLEAR", "CLEAR_HORIZON", "HORIZON", "MARGIN", "WAIT_LIMIT", "parse_obstacles",
           "yield_to_movers"]

#: how far ahead the robot's and the movers' motion is predicted [s]; 2 s, not 1 s: with 1 s a robot
#: sliding across a mover's track halted inside it, and the mover ran into it at rest (6 of 50
#: crossings of the obstacle course, examples/obstacles.toml; 0 of 50 with 2 s, and with 2.5 s)
HORIZON = 2.0
#: how long a waiting robot checks that no mover comes closer [s]
CLEAR_HORIZON = 1.0
#: a predicted clearance below this halts the robot [m]
MARGIN = 0.05
#: the way is clear when every mover is at least this far and not coming closer [m]
CLEAR = 0.15
#: the longest wait before the robot gives up (stop reason :data:`BLOCKED`) [s]
WAIT_LIMIT = 20.0
#: the sampling of the prediction (its error is at most half of it) [m]
SPACING = 0.02
#: ``stop_reason`` of a robot that waited longer than :data:`WAIT_LIMIT`
BLOCKED = 5


def parse_obstacles(text):
    """The moving obstacles of an ``obstacles`` parameter: specs joined by ``;`` (fixed ones dropped).

    Parameters
    ----------
    text : str
        ``"circle:X,Y,R@VX,VY;box:X,Y,W,H,DEG@VX,VY"``; blank for none.

    Returns
    -------
    list of Circle or Box
    """
    from .obstacles import parse_obstacle

    out = [parse_obstacle(s) for s in str(text or "").split(";") if s.strip()]
    return [o for o in out if o.moving]


def yield_to_movers(c, x, y, th, give_up):
    """The yield rule (before the guards); True when it set the commands itself.

    Parameters
    ----------
    c : SmcController
        The controller (its ``movers``, estimates, mode).
    x, y, th : float
        The measured pose.
    give_up : callable
        ``give_up(c, reason)``: the supervisor's stop for good (called with :data:`BLOCKED`).
    """
    movers, m, est = c.movers, c.mode, c.est
    if not movers:
        return False
    t = est.t
    if m.yield_since < 0.0:
        if m.phase not in RUNNING:
            return False
        ahead, _ = swept_clearance((x, y, th), est.u, est.om, HORIZON, movers, t=t, spacing=SPACING,
                                   alpha=c.params.alpha)
        if ahead >= MARGIN:
            return False
        m.yield_since = t
        c.go(Event.GUARD)
    if m.phase != Phase.RECOVER:      # a fault or a stop took over
        m.yield_since = -1.0
        return False
    c.hold(0.0, c.cmd.theta_d)
    if t - m.yield_since > WAIT_LIMIT:
        m.yield_since = -1.0
        give_up(c, BLOCKED)
        return True
    if c.stopped() and _clear(movers, (x, y, th), t):
        m.yield_since = -1.0
        c.begin_leg(Event.STOPPED, x, y, th)
    return True


def _clear(movers, pose, t):
    """Every mover at least :data:`CLEAR` away now, and not coming closer over :data:`CLEAR_HORIZON`."""
    now = min_clearance(pose, movers, t=t)
    later = min_clearance(pose, movers, t=t + CLEAR_HORIZON)
    return now >= CLEAR and later >= now
