"""The planner: a waypoint into the primitives of a leg, and the strategies that choose them.

A leg is a sequence of primitives (docs/controller.md, "Planner"): a pivot about one wheel
to a heading (REACH_S1, REACH_S2, TURN_PIVOT), a slide along a line to a stop point
(SLIDE_S1, STOP_S2) and the halt that ends it.  :func:`plan_leg` picks the first phase of
a leg from where the robot stands, by these strategies:

* the paper's leg: pivot onto S1 toward the target, slide, pivot to the final heading,
  slide on S2; on the final line already, only S2;
* an approach point on the final line when the target is too close for S1;
* landing the final pivot on an intermediate waypoint (:func:`landing_point`);
* turning in place when the target is under the robot (:func:`start_turn`);
* one brake dead: every pivot on the other (:func:`final_wheel` and the pivot choice);
* a brake stuck on: the leg of :class:`~.stuck_brake.StuckBrakeDriver`.

The functions take the controller ``c`` (its state parts ``c.leg``, ``c.est``, ...,
``c.params``, ``c.target``) and return the :class:`~.phases.Event` that starts the leg.
"""

import math

from .degraded import BRAKE_OFF_FAULTS
from .geometry import clamp, line_offsets, sign, wrap_angle
from .phases import EVENT

_PI = math.pi
#: the pivot start point diverges as the final turn approaches 180 deg; cap the half turn
MAX_HALF_TURN = math.radians(80.0)
#: turning in place (docs/controller.md, "Turning in place"): a target closer than
#: TURN_RADIUS [m], and less than TURN_LATERAL [m] beside the heading, with a heading change
#: above TURN_MIN is reached by pivots of at most TURN_STEP about alternating wheels with
#: the axle midpoint held on the target
TURN_RADIUS = 0.2
TURN_LATERAL = 0.05
TURN_MIN = math.radians(30.0)
TURN_STEP = math.radians(10.0)
#: a turn begins with a slide that puts the axle midpoint on the target when it is more than
#: this many position_tol off it; between the turn's pivots, when it strayed more than
#: TURN_RESLIDE [m] (a slide for every millimetre would double the time of the turn)
TURN_START_SHIFT = 2.0
TURN_RESLIDE = TURN_LATERAL / 2.0
#: weight of the lateral error from the final line in the choice of a turn's pivot wheel
#: (it matters more as the turn nears its end: divided by 1 + the heading left [rad])
TURN_LATERAL_WEIGHT = 4.0
#: near an approach point (this fraction of approach_distance) the leg goes to the waypoint
STAGING_FRACTION = 0.5
#: an intermediate waypoint at least this many approach distances away is landed on
LANDING_DISTANCES = 2.0
#: fixed-point steps of the landing point against the S1 heading (it moves little with psi)
LANDING_ITERATIONS = 4
#: the smallest |sin(Delta)| the stop point's cot(Delta) shift divides by
MIN_SIN_DELTA = 1e-6
#: a tie in the pivoting either way is resolved forward
DIRECTION_TIE = 1e-9


def plan_leg(c, x, y, th):
    """Plan the leg from ``(x, y, th)``: set ``c.leg`` and return the Event that starts it."""
    p = c.params
    leg = c.leg
    leg.landing = False
    if c.stuck is not None:
        return EVENT.START_STUCK      # the stuck-brake leg begins at STUCK_AIM
    if leg.approach is not None and not leg.turning and math.hypot(
            leg.approach[0] - x, leg.approach[1] - y) < STAGING_FRACTION * p.approach_distance:
        # the approach point is a staging point: near it the leg goes to the waypoint (a
        # bearing to a point a few cm away swings round as the pivot moves the CoM)
        leg.approach = None
        leg.staged = True
    if leg.approach is None:
        # (not with a failed actuator: the degraded modes plan their own legs)
        if not c.mode.fault:
            start = start_turn(c, x, y, th)
            if start is not None:
                return start
        leg.turning = 0.0
    xf, yf, thf, direction = c.target
    dx, dy = xf - x, yf - y
    # an intermediate waypoint far enough away is reached by landing the final pivot on it
    # (a closer one as a final target is: the approach logic below plans those)
    leg.landing = (leg.approach is None and not leg.turning
                   and c.mode.waypoint < len(c.waypoints) - 1
                   and math.hypot(dx, dy) >= LANDING_DISTANCES * p.approach_distance)
    e_c, e_l = line_offsets(x, y, xf, yf, thf)
    lateral, along = -e_l, -e_c        # of the target from the robot
    heading_off = abs(wrap_angle(th - thf))
    aligned = heading_off <= p.via_heading_tol
    on_line = abs(lateral) < p.line_tol and (aligned or math.hypot(dx, dy) < p.position_tol)
    # (from the approach point, half that: the target is approach_distance away there, and
    # a leg that began a hair inside it went to a new approach point at the same place)
    near = (STAGING_FRACTION if leg.staged else 1.0) * p.approach_distance
    if not on_line and leg.approach is None and math.hypot(dx, dy) < near:
        leg.approach = approach_point(xf, yf, thf, along, p.approach_distance)
        return plan_leg(c, x, y, th)
    if on_line:
        return _on_final_line(c, heading_off, along, direction, thf)
    leg.sigma = _direction(th, thf, math.atan2(dy, dx), direction)
    return EVENT.START_S1


def approach_point(xf, yf, thf, along, d):
    """The point on the final line ``d`` from the target on the robot's side (``along``: the
    target's offset ahead of the robot along the final heading)."""
    side = 1.0 if along <= 0.0 else -1.0
    return (xf - side * d * math.cos(thf), yf - side * d * math.sin(thf), thf, 0)


def _on_final_line(c, heading_off, along, direction, thf):
    """Already on the final line (paper: "it only uses S2"): slide, or pivot first."""
    p = c.params
    c.leg.sigma = float(direction) if direction else sign(along)
    # aligned within the parking tolerance: slide at once (the S2 law trims the heading on
    # the way); a pivot of a few tenths of a degree first would shift the whole leg in time
    # by a hair-trigger decision on heading_tol (with one brake, through the pivot: it ends
    # only once the yaw has stopped, and a slide begun at 0.05 rad/s turned the robot 4 deg
    # in 0.4 m to the side that brake cannot correct)
    slide = heading_off <= p.via_heading_tol and abs(along) > p.position_tol \
        and c.mode.fault not in BRAKE_OFF_FAULTS
    if slide:
        # the slide's desired heading is the final one: the supervisor's heading_lost check reads
        # theta_d before the STOP_S2 law sets it (a run that began on the line kept its reset
        # value 0 and stopped with "no progress" at once when the final heading was over 1 rad)
        c.cmd.theta_d = thf
    return EVENT.START_SLIDE_S2 if slide else EVENT.START_S2


def _direction(th, thf, bearing, direction):
    """Direction of travel of an S1 leg: the waypoint's, or the one that pivots least."""
    if direction:
        return float(direction)
    # drive the way that needs the least pivoting, now and at the final turn
    turns = {s: abs(wrap_angle(bearing + (0.0 if s > 0 else _PI) - th))
             + abs(wrap_angle(bearing + (0.0 if s > 0 else _PI) - thf)) for s in (1.0, -1.0)}
    return 1.0 if turns[1.0] <= turns[-1.0] + DIRECTION_TIE else -1.0


# ------------------------------------------------------------------ turning in place
def start_turn(c, x, y, th):
    """Turn in place when the target is within TURN_RADIUS and the heading far off.

    The axle midpoint ``M = C + R(theta) (alpha, 0)`` never moves sideways, so the CoM
    cannot turn in place; the closest a one-way turn stays is with ``M`` on the target
    (the CoM ``-alpha`` ahead of it).  First a straight slide puts ``M`` on the target
    along the heading, then pivots of at most TURN_STEP on alternating wheels (each
    chosen so that ``M`` stays nearest the target) turn to the final heading, and S2
    slides the CoM back onto the target.  The Event that starts it, or None.
    """
    p = c.params
    leg = c.leg
    xf, yf, thf, _ = c.target
    e = wrap_angle(thf - th)
    cs, sn = math.cos(th), math.sin(th)
    going = leg.turning != 0.0      # a turn under way goes on down to heading_tol
    # the axle midpoint can be put on the target only along the heading: the offset
    # beside it must be small (a turn about a point beside the target ends beside the line)
    beside = -sn * (x - xf) + cs * (y - yf)
    if math.hypot(xf - x, yf - y) >= TURN_RADIUS or abs(beside) >= TURN_LATERAL \
            or abs(e) <= (p.heading_tol if going else TURN_MIN):
        return None
    leg.turning = sign(e)
    shift = -p.alpha - (cs * (x - xf) + sn * (y - yf))
    # between pivots the midpoint is slid back only when it strayed (one wheel left to
    # pivot on, after a slip, moves it the same way at every pivot)
    if abs(shift) > (TURN_RESLIDE if going else TURN_START_SHIFT * p.position_tol):
        # a straight slide on the current heading (an approach target on its own line)
        leg.approach = (x + shift * cs, y + shift * sn, th, 0)
        # its desired heading is the current one (the supervisor's heading_lost check
        # reads theta_d before the STOP_S2 law sets it)
        c.cmd.theta_d = th
        return plan_leg(c, x, y, th)
    return EVENT.START_TURN


def next_turn_pivot(c, x, y, th):
    """Plan the next pivot of the turn in place: its heading goal and its wheel."""
    p = c.params
    xf, yf, thf, _ = c.target
    e = wrap_angle(thf - th)
    d = sign(e)
    goal = thf if abs(e) <= TURN_STEP else th + d * TURN_STEP
    remaining = abs(wrap_angle(thf - goal))
    best = None
    for side in (1.0, -1.0):
        # C' = C + (R(theta) - R(goal)) a_i about the wheel at a_i = (alpha, side b)
        y_i = side * p.b
        cx = x + (math.cos(th) - math.cos(goal)) * p.alpha - (math.sin(th) - math.sin(goal)) * y_i
        cy = y + (math.sin(th) - math.sin(goal)) * p.alpha + (math.cos(th) - math.cos(goal)) * y_i
        mx, my = cx + p.alpha * math.cos(goal) - xf, cy + p.alpha * math.sin(goal) - yf
        lat = -math.sin(thf) * mx + math.cos(thf) * my
        cost = mx * mx + my * my + TURN_LATERAL_WEIGHT * lat * lat / (1.0 + remaining)
        if best is None or cost < best[0]:
            best = (cost, side)
    leg = c.leg
    leg.turn_goal = wrap_angle(goal)
    leg.sigma = best[1] * d      # forward about the left wheel turns left (pivot = sigma sgn e)
    leg.pivot = 0.0
    leg.anchor = None
    c.laws.e_prev = None
    c.laws.edot = None
    c.laws.e_int = 0.0


# ------------------------------------------------------------------ S1 and the final pivot
def final_wheel(c, psi):
    """Body y of the wheel the final pivot from heading ``psi`` to the target's turns about."""
    y_p = -c.leg.sigma * c.params.b * sign(wrap_angle(psi - c.target[2]))
    return -y_p if not c.usable(sign(y_p)) else y_p   # one brake left: the pivot is on it


def landing_point(c, psi):
    """Where the final pivot from heading ``psi`` must start to land the CoM on the target.

    A pivot about the wheel at body ``a`` turns the robot rigidly about its ground point:
    from ``(C1, psi)`` to ``theta_f`` the CoM ends at ``C1 + (R(psi) - R(theta_f)) a``.
    """
    xf, yf, thf, _ = c.target
    ax, ay = c.params.alpha, final_wheel(c, psi)
    dx = (math.cos(psi) - math.cos(thf)) * ax - (math.sin(psi) - math.sin(thf)) * ay
    dy = (math.sin(psi) - math.sin(thf)) * ax + (math.cos(psi) - math.cos(thf)) * ay
    return xf - dx, yf - dy


def s1_aim(c, x, y):
    """Heading of the S1 line from ``(x, y)`` and the point it runs to (target or landing point)."""
    xf, yf = c.target[:2]
    back = 0.0 if c.leg.sigma > 0.0 else _PI
    psi = math.atan2(yf - y, xf - x) + back
    if not c.leg.landing:
        return psi, xf, yf
    for _ in range(LANDING_ITERATIONS):
        px, py = landing_point(c, psi)
        psi = math.atan2(py - y, px - x) + back
    return psi, px, py


def freeze_s1(c, psi):
    """Freeze the S1 line at heading ``psi`` and its stop point for the final pivot."""
    leg = c.leg
    psi = wrap_angle(psi)
    delta = wrap_angle(psi - c.target[2])
    if leg.landing:
        # an intermediate waypoint: the S1 line runs to where the final pivot starts
        # so that it lands the CoM on the waypoint (no creep back to it on S2)
        leg.line = (psi,) + landing_point(c, psi)
        leg.s_pivot = 0.0
        leg.cot = 0.0
        return
    xf, yf = c.target[:2]
    leg.line = (psi, xf, yf)
    # CoM lands on the final line after pivoting about the wheel at y_p
    y_p = final_wheel(c, psi)
    half = max(-MAX_HALF_TURN, min(MAX_HALF_TURN, 0.5 * delta))
    leg.s_pivot = -c.params.alpha + y_p * math.tan(half)
    # a lateral offset l from S1 lands the CoM l cos(Delta) off the final line; moving
    # the stop point by -l cot(Delta) compensates (bounded where Delta is small)
    leg.cot = math.cos(delta) / max(abs(math.sin(delta)), MIN_SIN_DELTA) * sign(math.sin(delta))


def s1_stop_distance(c, x, y):
    """Along S1 from ``(x, y)``: ``(theta_d of the line of sight, distance to the stop point)``."""
    p = c.params
    leg = c.leg
    psi, xt, yt = leg.line
    cs, sn = math.cos(psi), math.sin(psi)
    rx, ry = x - xt, y - yt
    along = cs * rx + sn * ry
    lateral = -sn * rx + cs * ry
    theta_d = wrap_angle(psi - leg.sigma * math.atan(lateral / p.lookahead))
    corr = clamp(lateral * leg.cot, -p.pivot_shift_max, p.pivot_shift_max)
    if leg.sigma * (leg.s_pivot - corr - along) * p.K1 < p.v_coast * p.K2:
        # the last stretch rolls free, its heading held only within free_band: the shift
        # is kept from where it began (else a few tenths of a degree of heading there
        # move the halt, times cot(Delta), and the rest of the run in time)
        corr = c.laws.corr if c.laws.corr is not None else corr
    c.laws.corr = corr
    return theta_d, leg.sigma * (leg.s_pivot - corr - along)


#: the line of sight on S2 is blended out over the last (this fraction of) approach_distance
S2_BLEND = 0.25
#: its lookahead is at most this many blend lengths (a short one on the last stretch)
S2_LOOKAHEAD = 2.0


def s2_heading(c, e_c, lateral):
    """Desired heading on S2: line of sight, blended out over the last stretch."""
    p = c.params
    d0 = S2_BLEND * p.approach_distance
    w = clamp((abs(e_c) - d0) / d0, 0.0, 1.0)
    lookahead = min(p.lookahead, S2_LOOKAHEAD * d0)
    return wrap_angle(c.target[2] - w * c.leg.sigma * math.atan(lateral / lookahead))
