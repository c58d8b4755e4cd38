"""Parking with one brake stuck on (issue 14): pivots about the stuck wheel, slides on both brakes.

With brake ``i`` stuck on the robot has two motions left (docs/faults.md, "A brake stuck on"):

* the other brake off: a drive force below the stuck wheel's grip pivots the robot about it
  (forward one way, backward the other), the wheel's ground point fixed;
* both brakes on: from rest the drive cannot break both wheels loose (``2 mu_s N`` = 17.7 N
  > ``F_max`` = 15 N on the nominal robot), but once the wheels slide their kinetic friction
  ``2 mu_k N`` = 13.7 N is below it: the robot slides straight (equal frictions put no yaw
  moment on it).  A *launch* gets it sliding: ``F_max`` with the other brake off until the
  stuck wheel's ground point has slid ``LAUNCH_SLIP``, then both brakes (forward only:
  pushed backward the stuck wheel, behind the centre, holds and the robot spins about it).
  The launch yaws the robot toward the stuck wheel; the yaw decays as the robot speeds up
  (the axle's ``m alpha u omega`` term) and adds up to ~19 deg on the nominal robot.

Plan, in terms of the stuck wheel's ground point ``W`` (it does not move in a pivot): after a
final pivot about it to the target heading the centre is at the target exactly when
``W = W_f = target + R(theta_f) (alpha, y_i)``.  So: pivot about ``W`` to face ``W_f``
(forward), less the launch yaw learnt from the last launch; launch; slide on both brakes
with a speed law on the distance left; halt (drive off, both brakes: ``2 mu_k g / 3`` =
4.6 m/s^2); repeat from rest until ``W`` is within
``STUCK_WHEEL_TOL`` of ``W_f``; then the final pivot.  Each repetition starts at rest, so
the learnt launch yaw and halting deceleration improve the next one.
"""

import math

from .degraded import BRAKE_ON_FAULTS  # (imported from here too)
from .geometry import body_point, wrap_angle
from .phases import PHASE

#: the launch ends once the stuck wheel's ground point has slid this far [m]
LAUNCH_SLIP = 0.005
#: a launch that turned the robot this far about the stuck wheel without making it slide:
#: the drive cannot break it loose [rad]
LAUNCH_TURN_MAX = math.radians(30.0)
#: the stuck wheel this close to where the final pivot must start: pivot and park [m]
STUCK_WHEEL_TOL = 0.015
#: launch yaw assumed before the first launch was seen [rad]
LAUNCH_YAW_PRIOR = 0.0
#: largest launch yaw learnt [rad]
LAUNCH_YAW_MAX = 0.6
#: deceleration of the speed law's approach on both brakes (below the halt's) [m/s^2]
APPROACH_DECEL = 2.0
#: re-plans from rest before the controller stops with "no progress"
MAX_LEGS = 8
#: the adapted force that holds a slide on both brakes starts at this multiple of F_slide
#: (one brake's compensation, two wheels braked)
BOTH_BRAKES_FORCE = 2.0
#: a stopped slide whose adapted force reached this fraction of F_max: the drive is too weak
WEAK_DRIVE = 0.97
#: a halt teaches its deceleration only from above this speed [m/s] and this distance [m]
LEARN_HALT_SPEED = 0.2
LEARN_HALT_DIST = 1e-3
#: the learnt halting deceleration stays within this floor [m/s^2] and multiple of a_halt
HALT_DECEL_MIN = 0.3
HALT_DECEL_MAX = 3.0

_PI = math.pi


def stuck_side(fault):
    """+1 when Brake 1 (left, ``y_r = +b``) is stuck on, -1 for Brake 2."""
    return 1.0 if fault == BRAKE_ON_FAULTS[0] else -1.0


def wheel_point(x, y, th, side, alpha, b):
    """Ground point of the wheel at body ``(alpha, side b)`` for the pose ``(x, y, th)``."""
    return body_point(x, y, th, alpha, side * b)


class StuckBrakeDriver:
    """The plan above: its stages are the controller's STUCK_ phases; it keeps what it learns.

    Parameters
    ----------
    fault : int
        ``brake_1_on`` or ``brake_2_on``.
    params : ControllerParams
        Geometry (``alpha``, ``b``), ``F_max``, ``v_max``, ``K2``, ``F_slide``,
        ``adapt_time``, ``a_halt``, ``heading_tol``, ``park_heading_tol``.
    """

    #: stages (phases of the controller), in order of a leg
    STAGES = (PHASE.STUCK_AIM, PHASE.STUCK_PIVOT, PHASE.STUCK_LAUNCH, PHASE.STUCK_SLIDE,
              PHASE.STUCK_HALT, PHASE.STUCK_FINAL, PHASE.PARKED)

    def __init__(self, fault, params):
        self.side = stuck_side(fault)
        self.params = params
        self.sigma = 1.0           # +1 forward leg
        self.aim = 0.0             # heading to pivot to before the launch [rad]
        self.launch_yaw = LAUNCH_YAW_PRIOR
        self.launch_heading = None
        self.a_stop = params.a_halt          # learnt halting deceleration [m/s^2]
        # adapted force that holds a slide on both brakes [N]
        self.F_both = min(params.F_max, BOTH_BRAKES_FORCE * params.F_slide)
        self.halt_from = None      # (x, y, v) where the halt began
        self.launch_wheel = (0.0, 0.0)
        self.legs = 0              # legs toward this goal so far
        self.goal = None           # the target the legs are for

    def get_state(self):
        """All state as plain values."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()
                if k != "params"}

    def set_state(self, state):
        """Restore :meth:`get_state`."""
        for k, v in state.items():
            setattr(self, k, tuple(v) if isinstance(v, list) else v)

    def target_wheel(self, target):
        """Where the stuck wheel must stand for the final pivot to put the centre on ``target``."""
        xf, yf, thf = target[:3]
        return wheel_point(xf, yf, thf, self.side, self.params.alpha, self.params.b)

    def update(self, stage, t, x, y, th, u, stopped, dt, target):
        """The leg's next stage and the commands for ``[t, t + dt]``.

        ``stage`` is the phase the leg is in (``STUCK_AIM``: a leg begins; ``STUCK_PIVOT``,
        ``STUCK_LAUNCH``, ``STUCK_SLIDE``, ``STUCK_HALT``, ``STUCK_FINAL``); ``u`` the
        estimated speed [m/s], ``stopped`` the controller's rest test, ``target`` the active
        waypoint ``(x_f, y_f, theta_f, ...)``.  Returns ``(stage, kind, F, heading)``: the
        stage reached (``PARKED`` once the final pivot is done) and what it asks for:
        ``"pivot"`` (``F`` None: the pivot law about the stuck wheel to ``heading``),
        ``"launch"`` (``F`` with the other brake off), ``"drive"`` (``F`` with both brakes,
        or half of it on the stuck one alone where the heading needs that turn; ``heading``
        the bearing of the wheel's goal), ``"halt"``, ``"parked"``, ``"no progress"`` or
        ``"too weak"``.
        """
        p = self.params
        wx, wy = wheel_point(x, y, th, self.side, p.alpha, p.b)
        fx, fy = self.target_wheel(target)
        dx, dy = fx - wx, fy - wy
        if stage == PHASE.STUCK_AIM:
            stage = self._aim(target, dx, dy)
            if stage == PHASE.STUCK_AIM:
                return stage, "no progress", 0.0, th
        if stage == PHASE.STUCK_PIVOT:
            if abs(wrap_angle(self.aim - th)) < p.heading_tol and stopped:
                stage = PHASE.STUCK_LAUNCH
                self.launch_heading = th
                self.launch_wheel = (wx, wy)
            else:
                return stage, "pivot", None, self.aim
        if stage == PHASE.STUCK_LAUNCH:
            # until the stuck wheel itself slides: its ground point moves (a pivot about it only
            # turns the robot; measured on the pose, not on lagging rate estimates)
            slid = math.hypot(wx - self.launch_wheel[0], wy - self.launch_wheel[1])
            if slid < LAUNCH_SLIP:
                if abs(wrap_angle(th - self.launch_heading)) > LAUNCH_TURN_MAX:
                    return stage, "too weak", 0.0, th      # F_max cannot break the stuck wheel loose
                return stage, "launch", self.sigma * p.F_max, self.aim
            stage = PHASE.STUCK_SLIDE
        if stage == PHASE.STUCK_SLIDE:
            answer = self._slide(x, y, th, u, stopped, dt, dx, dy)
            if answer is not None:
                return (stage,) + answer
            stage = PHASE.STUCK_HALT
        if stage == PHASE.STUCK_HALT:
            if not stopped:
                return stage, "halt", 0.0, th
            self._learn(x, y, th)
            return self.update(PHASE.STUCK_AIM, t, x, y, th, u, stopped, dt, target)
        if stage == PHASE.STUCK_FINAL:
            if not (abs(wrap_angle(target[2] - th)) < p.heading_tol and stopped):
                return stage, "pivot", None, target[2]
        return PHASE.PARKED, "parked", 0.0, th

    def _aim(self, target, dx, dy):
        """A leg begins: the final pivot when the wheel is at its goal, else aim a launch at it."""
        if self.goal != tuple(target[:3]):
            self.goal, self.legs = tuple(target[:3]), 0     # a new waypoint
        if math.hypot(dx, dy) <= STUCK_WHEEL_TOL:
            return PHASE.STUCK_FINAL
        if self.legs >= MAX_LEGS:
            return PHASE.STUCK_AIM
        self.legs += 1
        # forward legs only: pushed backward the stuck wheel (behind the centre,
        # alpha < 0) holds at F_max and the robot spins about it instead of sliding
        self.sigma = 1.0
        psi = math.atan2(dy, dx)
        # the launch yaws the robot toward the stuck wheel (left: counter-clockwise):
        # aim that much short
        self.aim = wrap_angle(psi - self.side * self.launch_yaw)
        return PHASE.STUCK_PIVOT

    def _slide(self, x, y, th, u, stopped, dt, dx, dy):
        """The slide on both brakes: ``(kind, F, heading)``, or None when the halt begins."""
        p = self.params
        along = self.sigma * (dx * math.cos(th) + dy * math.sin(th))
        v = self.sigma * u
        if stopped and self.F_both >= WEAK_DRIVE * p.F_max:
            return "too weak", 0.0, th      # F_max cannot keep both wheels sliding
        if along - max(v, 0.0) * (v / (2.0 * self.a_stop) + dt) <= 0.0:
            self.halt_from = (x, y, v)
            return None
        v_ref = min(p.v_max, math.sqrt(2.0 * APPROACH_DECEL * along))
        err = v_ref - v
        F = self.F_both + p.K2 * err
        if dt > 0.0:
            self.F_both = min(p.F_max, max(0.0, self.F_both + p.K2 / p.adapt_time * err * dt))
        return "drive", self.sigma * min(p.F_max, max(0.0, F)), math.atan2(dy, dx)

    def _learn(self, x, y, th):
        """The launch's yaw and the halt's deceleration, for the next leg."""
        if self.launch_heading is not None:
            # (bounded: a slide that curved on unequal wheels is not a launch to aim short by)
            yaw = wrap_angle(th - self.launch_heading) * self.side * self.sigma
            self.launch_yaw = min(LAUNCH_YAW_MAX, max(-LAUNCH_YAW_MAX, yaw))
            self.launch_heading = None
        if self.halt_from is not None:
            x0, y0, v0 = self.halt_from
            d = math.hypot(x - x0, y - y0)
            if v0 > LEARN_HALT_SPEED and d > LEARN_HALT_DIST:
                a_max = HALT_DECEL_MAX * self.params.a_halt
                self.a_stop = min(a_max, max(HALT_DECEL_MIN, v0 * v0 / (2.0 * d)))
            self.halt_from = None
