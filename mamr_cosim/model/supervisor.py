"""The supervisor: guards, stop reasons and the fault monitor's conclusions, as events.

It runs around the phase steps of every update (docs/controller.md, "Robustness"):

* before them, :func:`supervise`: a stop reason holds the robot for good; a pending one
  (giving up, a drive fault) holds it until at rest and then reports it; the guards
  (too fast, spinning in a pivot, the slide's heading lost) halt it with both brakes and
  plan the leg again from where it stopped (RECOVER);
* inside the pivots, :func:`slipped`: a pivot wheel that did not hold;
* after them, :func:`probe` (the stall probe that tells a dead drive from a stuck brake)
  and :func:`watch_faults` (the monitor's conclusion -> DRIVE_FAULT or BRAKE_FAULT).
"""

import math

from .degraded import BRAKE_OFF_FAULTS, DRIVE_FAULTS, degraded_params
from .geometry import body_point, sign, wheel, wrap_angle
from .phases import EVENT, PHASE, PIVOTING, RUNNING
from .stuck_brake import BRAKE_ON_FAULTS, StuckBrakeDriver
from .yielding import yield_to_movers

#: ``stop_reason`` output: why the controller gave up and holds the robot with both brakes
STOP_REASONS = {
    0: "",
    1: "drive too weak for the friction",
    2: "pivot wheel cannot hold",
    3: "no progress",
    4: "drive fault",
    5: "blocked: a moving obstacle stayed in the way",
}
#: the ``stop_reason`` of each cause (keys of STOP_REASONS)
TOO_WEAK, PIVOT_SLIPS, NO_PROGRESS = 1, 2, 3
#: the ``stop_reason`` of a robot braked to rest after its monitor named a drive fault
DRIVE_FAULT_STOP = 4
#: drive force of the probe that resolves an ambiguous stall [N]
PROBE_FORCE = 2.5
#: the speed guard halts above v_max + v_guard (filtered) and v_max + this v_guard (windowed)
WINDOW_GUARD = 0.5
#: the spin guard's windowed yaw rate must exceed this fraction of omega_guard too
WINDOW_SPIN = 0.5
#: after this many slips with both wheels' force caps at F_pivot_min the pivot cannot hold
MAX_SLIPS = 8
#: a slip needs the least motion of any point near the assumed wheel above this fraction of
#: slip_dist (5 mm: five times 1 mm pose noise differenced)
SLIP_MARGIN = 0.5
#: a force cap within this of F_pivot_min counts as at it [N]
CAP_TOL = 1e-9


def give_up(c, reason):
    """Stop for good: both brakes and no force from now, ``stop_reason`` once at rest."""
    c.mode.stopping = reason
    c.go(EVENT.GIVE_UP)
    c.hold(c.cmd.S, c.cmd.theta_d)


def supervise(c, x, y, th):
    """Stop reasons and the guards; True when it set the commands itself."""
    m = c.mode
    if m.stop_reason:
        c.hold(0.0, c.cmd.theta_d)
        return True
    # the drive lost (or stuck), or the controller gave up: both brakes, no force, and the
    # reason is reported once the robot is at rest (the run ends there: runner.ControllerStop)
    pending = DRIVE_FAULT_STOP if m.fault in DRIVE_FAULTS else m.stopping
    if pending:
        c.hold(0.0, c.cmd.theta_d)
        if c.at_rest():         # a test noise cannot pass by chance (issue 20)
            m.stop_reason = pending
            c.go(EVENT.AT_REST)
        return True
    if m.phase == PHASE.PARKED:
        return False
    if yield_to_movers(c, x, y, th, give_up):      # a mover ahead: halt, wait, plan the leg again
        return True
    if m.phase in RUNNING and _guard(c, th):
        m.replans += 1
        c.go(EVENT.GUARD)
    if m.phase == PHASE.RECOVER:
        c.hold(0.0, c.cmd.theta_d)
        if c.stopped():
            if m.replans > c.params.max_replans:
                give_up(c, NO_PROGRESS)
            else:
                c.begin_leg(EVENT.STOPPED, x, y, th)
        return True
    return False


def _guard(c, th):
    """Whether a guard trips: running away, spinning in a pivot, the slide's heading lost."""
    p, est, phase = c.params, c.est, c.mode.phase
    if abs(est.u) > p.v_max + p.v_guard and est.v_w > p.v_max + WINDOW_GUARD * p.v_guard:
        # running away: halt with both brakes, then plan the leg again from where it stopped
        return True
    if phase in PIVOTING and abs(est.om) > p.omega_guard and abs(est.om_w) > WINDOW_SPIN * p.omega_guard:
        # spinning (a pivot bounded near Kp e_max / Kd = 1 rad/s does not): about a stuck
        # wheel with free rolling nothing else takes the energy out (sliding with a 50 ms
        # step turns faster than that, and recovers)
        return True
    if phase in (PHASE.SLIDE_S1, PHASE.STOP_S2) and c.stuck is None \
            and abs(wrap_angle(c.cmd.theta_d - th)) > p.heading_lost:
        # the sliding law has lost the heading (a light robot on weak brakes spun round):
        # it cannot come back from there; halt and plan the leg again (when it was backward,
        # backward legs at this waypoint cruise slower: backward sliding is yaw-unstable,
        # more so at speed; a forward-only rule parked fewer, its final pivots larger)
        c.leg.no_back = c.leg.no_back or c.leg.sigma < 0.0
        return True
    return False


def wheel_moved(anchor, x, y, th, bx, by, slip_dist, geometry_tol):
    """Whether the held wheel moved: no ground point near the assumed wheel stayed put.

    The wheel the controller assumes at body ``(bx, by)`` may truly be anywhere within
    ``geometry_tol`` of it (alpha and b are measured, not known).  A body point
    ``q = a + e`` moved by ``D(q) = D(a) + (R(th) - R(th0)) e`` since the pivot began, and
    ``R(th) - R(th0)`` is ``2 sin(dth / 2)`` times a rotation, so the least any point
    within ``geometry_tol`` of ``a`` moved is ``|D(a)| - 2 geometry_tol |sin(dth / 2)|``.
    The wheel moved when the assumed point moved more than ``slip_dist`` and that least
    motion exceeds :data:`SLIP_MARGIN` ``slip_dist`` (the pose noise's share): a pivot about
    a wheel up to ``geometry_tol`` from where the controller assumes it is no slip, and a
    pivot that is no rotation about a point that near is one, seen as early as without the
    allowance while the pivot has turned little (``2 geometry_tol sin(dth / 2)`` below half
    of ``slip_dist``: 6.4 deg).

    Parameters
    ----------
    anchor : tuple
        ``(x, y, th0)``: the assumed wheel's ground point and the heading when the pivot began.
    x, y, th : float
        The measured pose now.
    bx, by : float
        Body point of the assumed wheel [m].
    slip_dist, geometry_tol : float
        ``slip_dist`` and ``slip_geometry_tol`` of :class:`~.params.ControllerParams` [m].

    Returns
    -------
    bool
    """
    ax, ay, th0 = anchor
    px, py = body_point(x, y, th, bx, by)
    moved = math.hypot(px - ax, py - ay)
    least = moved - 2.0 * geometry_tol * abs(math.sin(0.5 * (th - th0)))
    return moved > slip_dist and least > SLIP_MARGIN * slip_dist


def slipped(c, x, y, th):
    """True when the pivot wheel slid off its anchor: a smaller force cap, then SETTLE."""
    p, leg = c.params, c.leg
    if leg.pivot == 0.0 or leg.anchor is None:
        return False
    if not wheel_moved(leg.anchor, x, y, th, p.alpha, leg.pivot * p.b, p.slip_dist, p.slip_geometry_tol):
        return False
    # the held wheel did not hold: a smaller pivot force, after a full stop
    c.mode.slips += 1
    cap = c.adapt.F_pivot
    w = wheel(leg.pivot).index
    gave_up = max(cap) <= p.F_pivot_min + CAP_TOL and c.mode.slips > MAX_SLIPS
    if gave_up:
        give_up(c, PIVOT_SLIPS)
    cap[w] = max(p.F_pivot_min, p.slip_factor * min(cap[w], abs(c.cmd.F_d) or cap[w]))
    if not gave_up:
        c.go(EVENT.SLIPPED)
    c.hold(c.cmd.S, c.cmd.theta_d)
    return True


def probe(c):
    """An ambiguous stall (a dead drive, or the other brake stuck on): the probe's commands.

    Both brakes off with a drive force tell them apart (a stuck brake pivots the robot
    about itself), gently (a pivot about the stuck wheel must stay below the monitor's
    spin limit) and one direction throughout (the pivot law's demand flips as a stuck
    brake turns the robot, and a probe pushing to and fro never holds a force the monitor
    can judge).
    """
    m = c.mode
    if c.monitor.suspects and not m.fault:
        if not m.probe_sign:
            m.probe_sign = sign(c.cmd.F_d)
        c.set(PROBE_FORCE * m.probe_sign, False, False, c.cmd.S, c.cmd.theta_d)
    else:
        m.probe_sign = 0.0


def watch_faults(c, t, x, y, th):
    """The monitor takes the measured pose and the commands just set; react to a new fault."""
    m, cmd = c.mode, c.cmd
    code = c.monitor.update(t, x, y, th, cmd.F_d, cmd.brake_left, cmd.brake_right)
    if code == m.fault:
        return
    m.fault, m.fault_time = code, c.monitor.fault_time
    if code in DRIVE_FAULTS:
        c.go(EVENT.DRIVE_FAULT)
        supervise(c, x, y, th)      # brake at once, in this step
    c.params = degraded_params(code, c.nominal_params)
    if (code in BRAKE_ON_FAULTS or code in BRAKE_OFF_FAULTS) and m.phase != PHASE.PARKED:
        # a brake stuck on: halt on both, then pivots about it and slides on both;
        # one brake dead: halt, then plan the leg again with every pivot on the other
        if code in BRAKE_ON_FAULTS:
            c.stuck = StuckBrakeDriver(code, c.nominal_params)
        c.go(EVENT.BRAKE_FAULT)
        c.leg.pivot = 0.0
        c.leg.anchor = None
        supervise(c, x, y, th)
