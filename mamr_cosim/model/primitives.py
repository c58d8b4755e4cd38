"""One update of each phase: the primitive it runs, and the events it finds.

The primitives are ``Pivot(wheel, goal)`` (REACH_S1, REACH_S2, TURN_PIVOT, STUCK_PIVOT,
STUCK_FINAL), ``Slide(line, stop)`` with the halt that ends it (SLIDE_S1 / HALT_S1,
STOP_S2 / HALT_S2) and ``Halt(then=...)`` (the settles, TURN_WAIT, PARKED).  Each step
takes the controller ``c`` and the measured pose, computes the primitive's errors from the
planner's geometry, runs the tracker's law, names an :class:`~.phases.Event` through
``c.go`` when one happens, and returns True once the step's commands are set (False: the
next phase runs in the same update).
"""

import math

from . import planner, tracker
from .degraded import BRAKE_OFF_FAULTS, ONE_BRAKE_REST_RATE
from .geometry import LEFT, RIGHT, body_point, line_offsets, sign, wheel, wrap_angle
from .phases import EVENT, PHASE
from .stuck_brake import stuck_side
from .supervisor import NO_PROGRESS, TOO_WEAK, give_up, slipped

#: a pivot wheel is chosen against the other's adapted force cap only beyond this [N]
CAP_TOL = 1e-9
#: a hold at a waypoint is over this much before its end time (float times) [s]
HOLD_TOL = 1e-12
#: the stuck-brake slide on the stuck brake alone pushes with this fraction of its force
#: (one wheel's friction instead of two)
ALONE_FORCE = 0.5


# ------------------------------------------------------------------ Pivot(wheel, goal)
def pivot_done(c):
    """Whether a pivot within heading_tol has stopped turning.

    With both brakes the halt locks the robot: below ``rate_tol`` is enough.  With one
    brake a pivot about its wheel coasts on (a locked wheel is a frictionless pivot), and
    whatever yaw rate is left when the slide begins keeps turning the robot as it speeds
    up: 0.04 rad/s left 1.6 deg on exp1's S1, to the side the one brake cannot correct.
    So it ends only when the monitor's least-squares yaw rate is below ONE_BRAKE_REST_RATE.
    """
    if c.mode.fault not in BRAKE_OFF_FAULTS:
        return abs(c.est.om) < c.params.rate_tol
    m = c.monitor
    return (m.estimate_ready and abs(m.omega) < ONE_BRAKE_REST_RATE
            and abs(c.est.om) < c.params.rate_tol)


def pivot_force(c, e, edot):
    """The pivot's drive force (None within heading_tol: both brakes stop the turn).

    The first call of a pivot picks its wheel: ``sigma sgn(e)``, or the other one when that
    wheel slipped before or its brake is dead (force reversed: the same turn).
    """
    p, leg = c.params, c.leg
    if leg.pivot == 0.0:
        leg.pivot = leg.sigma * sign(e)
        mine, other = c.adapt.F_pivot if leg.pivot > 0.0 else c.adapt.F_pivot[::-1]
        if mine < p.slip_factor * other - CAP_TOL or not c.usable(leg.pivot):
            leg.pivot = -leg.pivot
        px, py, pth = c.est.prev_pose
        leg.anchor = body_point(px, py, pth, p.alpha, leg.pivot * p.b) + (pth,)
    if abs(e) < p.heading_tol and c.mode.fault not in BRAKE_OFF_FAULTS:
        return None
    cap = c.adapt.F_pivot[wheel(leg.pivot).index]
    return tracker.pivot_pd(c.laws, c.est.dt, p, leg.pivot, cap, e, edot)


def pivot(c, e, edot, S, theta_d):
    """Command one step of the pivot (both brakes once within tolerance)."""
    F = pivot_force(c, e, edot)
    if F is None:
        c.hold(S, theta_d)
    else:
        c.set(F, c.leg.pivot > 0.0, c.leg.pivot < 0.0, S, theta_d)


def settle(c, e):
    """Halt after a slip: both brakes (last S, theta_d) until at rest, then pivot again."""
    tracker.error_rate(c.laws, c.est, e, c.params.rate_filter)   # (its filter runs on)
    c.hold(c.cmd.S, c.cmd.theta_d)
    if c.stopped():
        c.leg.pivot = 0.0
        c.leg.anchor = None
        c.laws.e_prev = None
        c.go(EVENT.STOPPED)
    return True


def reach_s1(c, t, x, y, th):
    """REACH_S1: pivot until the heading points along S1, then freeze S1."""
    p = c.params
    psi = planner.s1_aim(c, x, y)[0]
    e = wrap_angle(psi - th)
    edot = tracker.error_rate(c.laws, c.est, e, p.rate_filter)
    if slipped(c, x, y, th):
        return True
    if abs(e) < p.heading_tol and pivot_done(c):
        planner.freeze_s1(c, psi)
        c.go(EVENT.ALIGNED)
        return False
    pivot(c, e, edot, edot + p.lambda1 * e, wrap_angle(psi))
    return True


def settle_s1(c, t, x, y, th):
    """SETTLE_S1: the REACH_S1 pivot's settle."""
    return settle(c, wrap_angle(planner.s1_aim(c, x, y)[0] - th))


def reach_s2(c, t, x, y, th):
    """REACH_S2: pivot to the final heading, then slide on S2 (or halt, landed)."""
    p = c.params
    xf, yf, thf, _ = c.target
    e = wrap_angle(thf - th)
    edot = tracker.error_rate(c.laws, c.est, e, p.rate_filter)
    if slipped(c, x, y, th):
        return True
    if abs(e) < p.heading_tol and pivot_done(c):
        e_c, lateral = line_offsets(x, y, xf, yf, thf)
        c.leg.sigma = -sign(e_c) if abs(e_c) > p.position_tol else c.leg.sigma
        c.go(EVENT.ALIGNED)
        # the pivot landed on the intermediate waypoint: halt where it is (a creep of a few
        # millimetres at v_coast would turn the landing's scatter into the next leg's time)
        c.leg.landed = c.leg.landing and abs(e_c) <= p.position_tol and abs(lateral) <= p.lateral_tol
        return False
    pivot(c, e, edot, edot + p.lambda2 * e, c.target[2])
    return True


def settle_s2(c, t, x, y, th):
    """SETTLE_S2: the REACH_S2 pivot's settle."""
    return settle(c, wrap_angle(c.target[2] - th))


# ------------------------------------------------------------------ turning in place
def turn_pivot(c, t, x, y, th):
    """TURN_PIVOT: one pivot of the turn in place (intermediate ones within via_heading_tol)."""
    p = c.params
    goal = c.leg.turn_goal
    e = wrap_angle(goal - th)
    edot = tracker.error_rate(c.laws, c.est, e, p.rate_filter)
    if slipped(c, x, y, th):
        return True
    last = goal == wrap_angle(c.target[2])
    # intermediate pivots end within via_heading_tol: the next one is planned from the
    # heading reached, so their errors do not add up
    if abs(e) < (p.heading_tol if last else p.via_heading_tol) and abs(c.est.om) < p.rate_tol:
        c.go(EVENT.ALIGNED)
        c.hold(0.0, goal)
        return True
    pivot(c, e, edot, edot + p.lambda2 * e, goal)
    return True


def turn_settle(c, t, x, y, th):
    """TURN_SETTLE: a turn pivot's settle."""
    return settle(c, wrap_angle(c.leg.turn_goal - th))


def turn_wait(c, t, x, y, th):
    """TURN_WAIT: both brakes until at rest; then S2 (turned) or the next pivot or slide."""
    c.hold(0.0, c.leg.turn_goal)
    if not c.stopped():
        return True
    xf, yf, thf, _ = c.target
    if abs(wrap_angle(thf - th)) < c.params.heading_tol:
        c.leg.turning = 0.0
        e_c = line_offsets(x, y, xf, yf, thf)[0]
        c.leg.sigma = -sign(e_c)
        c.go(EVENT.TURN_DONE)
        return False
    # the next pivot, or first a slide that puts the axle midpoint back on the target
    c.begin_leg(EVENT.PLAN, x, y, th)
    return False


# ------------------------------------------------------------------ Slide(line, stop)
def slide_rate(c, e):
    """Error rate of the S1 sliding law: in the free-rolling state the monitor's
    least-squares yaw rate (over its window), not the filtered difference over one step.

    Rolling free, a brake engages only when |S| leaves free_band; at a 5 ms step 0.25 deg
    of heading noise put the difference's noise far beyond it, and every engagement of a
    brake the drive cannot beat held a 5.7 kg robot to 0.08 m/s (the time limit at 11 m).
    (On S2, short and final, the one-step rate: with the window there one more manoeuvre
    of examples/robustness.toml missed.)
    """
    edot = tracker.error_rate(c.laws, c.est, e, c.params.rate_filter)   # (its filter runs on)
    if c.adapt.free and c.monitor.estimate_ready:
        return -c.monitor.omega
    return edot


def slide_law(c, dist, S, theta_d):
    """The sliding law toward a stop point ``dist`` ahead: brakes by sgn(S), a speed loop."""
    p, leg, laws, adapt = c.params, c.leg, c.laws, c.adapt
    sigma = leg.sigma
    v = sigma * c.est.u
    h = c.est.dt
    t = c.est.t
    v_top = tracker.BACK_SLOW * p.v_max if leg.no_back and sigma < 0.0 else p.v_max
    v_ref = tracker.speed_reference(laws, p, t, h, dist, v_top,
                                    leg.landing and c.mode.phase == PHASE.SLIDE_S1)
    K2 = tracker.loop_gain(p, h)
    one_brake = c.mode.fault in BRAKE_OFF_FAULTS
    left, right = tracker.slide_brakes(p, S, sigma, v, v_ref, adapt.free or laws.coast or one_brake,
                                       one_brake)
    # a dead brake is never called on: free rolling instead
    left, right = left and c.usable(LEFT.side), right and c.usable(RIGHT.side)
    left, right = tracker.brake_dwell(laws, t, p, left, right, c.cmd.brake_left, c.cmd.brake_right,
                                      adapt.free)
    one = left or right
    F_des = tracker.drive_force(adapt, p, h, K2, v_ref, v, one)
    tracker.watch_drive(adapt, t, p, v, v_ref)
    F = tracker.modulated(laws, h, F_des if one_brake and not one else max(F_des, 0.0), p.F_min, p.F_max)
    c.set(sigma * F, left, right, S, theta_d)


def halted(c, dist, S, theta_d):
    """Slide toward a stop point ``dist`` ahead, halting there; True once the halt is at rest."""
    if c.mode.phase in (PHASE.SLIDE_S1, PHASE.STOP_S2):
        v = c.leg.sigma * c.est.u
        if tracker.stop_ahead(dist, v, c.adapt.a_hat, c.est.dt, c.params.halt_margin):
            c.adapt.halt_start = (c.est.prev_pose[0], c.est.prev_pose[1], v)
            c.go(EVENT.AT_STOP)
        else:
            slide_law(c, dist, S, theta_d)
            return False
    c.hold(S, theta_d)
    if not c.stopped():
        return False
    tracker.learn_halt(c.adapt, c.est.prev_pose, c.params)
    return True


def slide_s1(c, t, x, y, th):
    """SLIDE_S1 and HALT_S1: along the frozen line S1 to the final pivot's start point."""
    p = c.params
    theta_d, dist = planner.s1_stop_distance(c, x, y)
    e = wrap_angle(theta_d - th)
    frozen = c.mode.phase == PHASE.HALT_S1 or c.laws.coast
    S = tracker.surface(c.laws, c.est.dt, p, e, slide_rate(c, e), p.lambda1, frozen)
    if not halted(c, dist, S, theta_d):
        return True
    c.go(EVENT.STOPPED)
    c.leg.pivot = 0.0
    return False


def stop_s2(c, t, x, y, th):
    """STOP_S2 and HALT_S2: slide on S2 to the target, then judge the halt."""
    p = c.params
    xf, yf, thf, _ = c.target
    e_c, lateral = line_offsets(x, y, xf, yf, thf)
    theta_d = planner.s2_heading(c, e_c, lateral)
    e_d = wrap_angle(theta_d - th)
    edot = tracker.error_rate(c.laws, c.est, e_d, p.rate_filter)
    frozen = c.mode.phase == PHASE.HALT_S2 or c.laws.coast
    S = tracker.surface(c.laws, c.est.dt, p, e_d, edot, p.lambda2, frozen)
    if c.mode.arriving:
        # the halt was accepted: PARKED once at rest (issue 20), not judged again on new noise
        c.hold(S, theta_d)
        if not c.at_rest():
            return True
        arrive(c, t)
        return False
    if not halted(c, 0.0 if c.leg.landed else -c.leg.sigma * e_c, S, theta_d):
        return True
    return judge_halt(c, t, x, y, th, e_c, lateral, S, theta_d)


def judge_halt(c, t, x, y, th, e_c, lateral, S, theta_d):
    """Halted on S2: accept, correct the heading, start the leg again from here, or slide again."""
    p = c.params
    xf, yf, thf, _ = c.target
    e = wrap_angle(thf - th)
    via = c.leg.approach is None and c.mode.waypoint < len(c.waypoints) - 1
    if c.leg.approach is not None and not c.leg.turning:
        # an approach point needs no precision: the leg from it plans from where it halted
        arrive(c, t)
        return False
    # (the distance too, from the poses of the last stop_window at rest: lateral_tol and
    # position_tol together reach 20.6 mm at the corner, and with 0.9 mm of noise one
    # frame's luck parked a sweep robot 20.5 mm off)
    w = c.est.window
    mx, my = sum(q[1] for q in w) / len(w), sum(q[2] for q in w) / len(w)
    heading_tol = p.via_heading_tol if via else p.park_heading_tol
    accept = (abs(e) <= heading_tol and abs(lateral) <= p.lateral_tol and abs(e_c) <= p.position_tol
              and math.hypot(mx - xf, my - yf) <= p.lateral_tol)
    if not accept:
        # a bounded number of corrections per waypoint, then a reasoned stop (the robot
        # at rest, both brakes) instead of re-approaching until the time limit
        c.mode.attempts += 1
        if c.mode.attempts > p.max_attempts:
            give_up(c, NO_PROGRESS)
            c.hold(S, theta_d)
            return True
    if abs(e) > heading_tol:
        c.go(EVENT.HEADING_OFF)
        c.leg.pivot = 0.0
    elif abs(lateral) > p.lateral_tol:
        c.begin_leg(EVENT.OFF_LINE, x, y, th)
    elif abs(e_c) > p.position_tol:
        c.leg.sigma = -sign(e_c)
        c.go(EVENT.SHORT)
    elif not accept:
        c.begin_leg(EVENT.OFF_LINE, x, y, th)     # within both, but too far at the corner
    elif c.leg.approach is None and not c.at_rest():
        c.mode.arriving = True      # PARKED only at rest by the test noise cannot pass (issue 20)
        return True
    else:
        arrive(c, t)
    return False


# ------------------------------------------------------------------ Halt(then=...)
def arrive(c, t):
    """At the active target: the approach point (plan on to the waypoint) or the waypoint."""
    leg, mode = c.leg, c.mode
    if leg.approach is not None:
        leg.approach = None
        leg.staged = not leg.turning
        x, y, th = c.est.prev_pose
        c.begin_leg(EVENT.APPROACH_REACHED, x, y, th)
        return
    mode.attempts = 0
    leg.staged = False
    leg.no_back = False
    c.go(EVENT.ARRIVED)
    if mode.waypoint >= len(c.waypoints) - 1:
        mode.parked = True
    mode.hold_until = t + c.params.hold_time


def parked(c, t, x, y, th):
    """PARKED: both brakes; at an intermediate waypoint, after hold_time the next leg."""
    c.hold(0.0, c.target[2])
    if not c.mode.parked and t >= c.mode.hold_until - HOLD_TOL:
        c.mode.waypoint += 1
        c.begin_leg(EVENT.HOLD_OVER, x, y, th)
        return False
    return True


# ------------------------------------------------------------------ a brake stuck on
#: the stuck-brake leg's stage reached -> the event that enters it
_STUCK_EVENTS = {PHASE.STUCK_PIVOT: EVENT.AIM_PIVOT, PHASE.STUCK_FINAL: EVENT.FINAL_PIVOT,
                 PHASE.STUCK_LAUNCH: EVENT.LAUNCH, PHASE.STUCK_SLIDE: EVENT.DRIVE,
                 PHASE.STUCK_HALT: EVENT.HALT}
#: a settle is its pivot's stage to the leg
_SETTLED = {PHASE.STUCK_SETTLE: PHASE.STUCK_PIVOT, PHASE.STUCK_FINAL_SETTLE: PHASE.STUCK_FINAL}
#: the answers that are a stage's motion (the others: parked, or giving up)
_MOTIONS = frozenset({"pivot", "launch", "drive", "halt"})


def stuck_leg(c, t, x, y, th):
    """A brake stuck on: the stage :class:`~.stuck_brake.StuckBrakeDriver` reaches and its commands."""
    phase = c.mode.phase
    stage = _SETTLED.get(phase, phase)
    stage, kind, F, heading = c.stuck.update(stage, t, x, y, th, c.est.u, c.stopped(), c.est.dt, c.target)
    if kind in _MOTIONS and stage != _SETTLED.get(phase, phase):
        if c.go(_STUCK_EVENTS[stage]):
            c.leg.pivot = 0.0
    side = stuck_side(c.mode.fault)
    if kind == "pivot":
        e = wrap_angle(heading - th)
        if c.mode.phase in _SETTLED:
            settle(c, e)
            return
        edot = tracker.error_rate(c.laws, c.est, e, c.params.rate_filter)
        if slipped(c, x, y, th):
            return
        pivot(c, e, edot, edot + c.params.lambda1 * e, heading)
    elif kind == "launch":
        c.set(F, side > 0.0, side < 0.0, 0.0, heading)
    elif kind == "drive":
        stuck_drive(c, th, F, heading, side)
    elif kind == "parked":
        c.hold(0.0, c.target[2])
        if c.at_rest():     # PARKED only at rest by the test noise cannot pass (issue 20)
            arrive(c, t)
    else:
        c.hold(0.0, c.cmd.theta_d)
        if kind == "no progress":
            give_up(c, NO_PROGRESS)
        elif kind == "too weak":
            give_up(c, TOO_WEAK)


def stuck_drive(c, th, F, heading, side):
    """The stuck-brake slide: both brakes, or the stuck one alone where the surface asks.

    On both brakes the robot slides straight (equal wheels) or curves toward the stronger
    one; the stuck brake alone yaws it toward the stuck wheel: used where the sliding
    surface asks for that turn (the other way nothing turns it: docs/faults.md).
    """
    p = c.params
    e = wrap_angle(heading - th)
    S = tracker.surface(c.laws, c.est.dt, p, e, tracker.error_rate(c.laws, c.est, e, p.rate_filter),
                        p.lambda1, c.laws.coast)
    alone = side * S > p.free_band
    c.set(ALONE_FORCE * F if alone else F, side > 0.0 or not alone, side < 0.0 or not alone, S, heading)


#: the step of each phase the controller dispatches to (the supervisor runs the others)
STEPS = {
    PHASE.REACH_S1: reach_s1, PHASE.SETTLE_S1: settle_s1,
    PHASE.SLIDE_S1: slide_s1, PHASE.HALT_S1: slide_s1,
    PHASE.REACH_S2: reach_s2, PHASE.SETTLE_S2: settle_s2,
    PHASE.STOP_S2: stop_s2, PHASE.HALT_S2: stop_s2,
    PHASE.TURN_PIVOT: turn_pivot, PHASE.TURN_SETTLE: turn_settle, PHASE.TURN_WAIT: turn_wait,
    PHASE.PARKED: parked,
}
