"""The controller's manoeuvres as kinematic primitives: what path a list of waypoints makes.

:func:`predict_path` replays the decisions of :class:`~mamr_cosim.model.controller.SmcController`
(``_begin_leg``, the turn in place, the approach point, the pivot start point and the
landing point; docs/controller.md) on an ideal robot that ends every phase exactly where
the law aims: pivots about a braked wheel end on their heading goal, slides end on their
stop point, halts are instant.  The result is a list of :class:`Pivot` and :class:`Slide`
primitives from the start through every waypoint.  Robot-level effects (the PD's last
half degree, the halt's few millimetres, a slip) are not in it: their size against real
runs is measured in docs/obstacles.md.
"""

import math
from dataclasses import dataclass

from ..model.controller import Phase
from ..model.geometry import line_offsets, wrap_angle
from ..model.params import ControllerParams

_PI = math.pi
# constants of the controller (mamr_cosim/model/controller.py), repeated here: the
# planner predicts what that code does (tests/test_planning.py checks them against runs)
_MAX_HALF_TURN = math.radians(80.0)
_TURN_RADIUS = 0.2
_TURN_LATERAL = 0.05
_TURN_MIN = math.radians(30.0)
_TURN_STEP = math.radians(10.0)
# a final pivot (after S1 to a final target) beyond this starts far past the target
_BIG_FINAL_TURN = math.radians(150.0)
# a pivot this close to a half turn may go either way on the robot
_AMBIGUOUS = math.radians(170.0)


def _sgn(v):
    return 1.0 if v >= 0.0 else -1.0


@dataclass(frozen=True)
class Pivot:
    """A rigid rotation about the ground point of a braked wheel.

    Parameters
    ----------
    x, y, theta : float
        Pose of the centre of mass where it begins [m, m, rad].
    wheel : float
        Body y of the braked wheel [m] (``+b`` Brake 1, left; ``-b`` Brake 2, right); the
        wheel is at body ``(alpha, wheel)``.
    alpha : float
        Body x of the wheel axle [m].
    turn : float
        Signed heading change [rad] (positive: to the left).
    phase : int
        The controller's phase (:class:`~mamr_cosim.model.controller.Phase`) while it turns.
    """

    x: float
    y: float
    theta: float
    wheel: float
    alpha: float
    turn: float
    phase: int = int(Phase.REACH_S1)

    def pose(self, f):
        """Pose at the fraction ``f`` (0 to 1) of the turn."""
        th1 = self.theta + f * self.turn
        c0, s0 = math.cos(self.theta), math.sin(self.theta)
        c1, s1 = math.cos(th1), math.sin(th1)
        a, w = self.alpha, self.wheel
        return (self.x + (c0 - c1) * a - (s0 - s1) * w,
                self.y + (s0 - s1) * a + (c0 - c1) * w, th1)

    @property
    def end(self):
        """Pose where it ends."""
        return self.pose(1.0)

    @property
    def centre(self):
        """Ground point of the braked wheel (it does not move)."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return self.x + c * self.alpha - s * self.wheel, self.y + s * self.alpha + c * self.wheel


@dataclass(frozen=True)
class Slide:
    """A straight slide of the centre of mass at a fixed heading.

    Parameters
    ----------
    x, y, theta : float
        Pose where it begins [m, m, rad].
    x1, y1 : float
        Where the centre of mass ends [m].
    phase : int
        The controller's phase while it slides (``SLIDE_S1`` or ``STOP_S2``).
    """

    x: float
    y: float
    theta: float
    x1: float
    y1: float
    phase: int = int(Phase.SLIDE_S1)

    def pose(self, f):
        """Pose at the fraction ``f`` (0 to 1) of the slide."""
        return self.x + f * (self.x1 - self.x), self.y + f * (self.y1 - self.y), self.theta

    @property
    def end(self):
        """Pose where it ends."""
        return self.x1, self.y1, self.theta

    @property
    def length(self):
        """Distance slid [m]."""
        return math.hypot(self.x1 - self.x, self.y1 - self.y)


class _Replay:
    """The controller's leg planning on an ideal robot (one waypoint list, from one pose)."""

    def __init__(self, params, waypoints):
        self.p = params
        self.waypoints = [tuple(w) for w in waypoints]
        self.out = []
        self.detour = None
        self.staged = False
        self.turning = 0.0
        self.waypoint = 0
        self.sigma = 1.0
        self.landing = False
        self.first = True
        #: where the ideal replay is known to part from the controller (reasons, in words)
        self.doubts = []

    # -- the controller's geometry (SmcController._final_wheel, _landing_point, _s1_aim)
    @property
    def target(self):
        return self.detour if self.detour is not None else self.waypoints[self.waypoint]

    def final_wheel(self, psi):
        return -self.sigma * self.p.b * _sgn(wrap_angle(psi - self.target[2]))

    def landing_point(self, psi):
        p = self.p
        xf, yf, thf, _ = self.target
        ax, ay = p.alpha, self.final_wheel(psi)
        dx = (math.cos(psi) - math.cos(thf)) * ax - (math.sin(psi) - math.sin(thf)) * ay
        dy = (math.sin(psi) - math.sin(thf)) * ax + (math.cos(psi) - math.cos(thf)) * ay
        return xf - dx, yf - dy

    def s1_aim(self, x, y):
        xf, yf = self.target[:2]
        back = 0.0 if self.sigma > 0.0 else _PI
        psi = math.atan2(yf - y, xf - x) + back
        if not self.landing:
            return psi, xf, yf
        for _ in range(4):
            px, py = self.landing_point(psi)
            psi = math.atan2(py - y, px - x) + back
        return psi, px, py

    # -- primitives
    def pivot(self, pose, goal, phase, wheel=None, turn=None):
        """Pivot from ``pose`` to heading ``goal`` the short way (or by ``turn``); the wheel as
        _pivot_force picks it."""
        x, y, th = pose
        e = wrap_angle(goal - th) if turn is None else turn
        if wheel is None:
            wheel = self.sigma * _sgn(e) * self.p.b
        if e == 0.0:
            return pose
        if abs(e) > _AMBIGUOUS and turn is None or abs(wrap_angle(goal - th)) > _AMBIGUOUS:
            # near a half turn the way the controller turns is decided by a hair of the heading
            self.doubts.append(f"a pivot of {math.degrees(abs(e)):.0f} deg (the way it turns is not certain)")
        piv = Pivot(x, y, th, wheel, self.p.alpha, e, int(phase))
        self.out.append(piv)
        return piv.end

    def slide(self, pose, x1, y1, phase):
        x, y, th = pose
        if math.hypot(x1 - x, y1 - y) > 0.0:
            self.out.append(Slide(x, y, th, x1, y1, int(phase)))
        return x1, y1, th

    # -- the leg logic (SmcController._begin_leg and what follows it)
    def run(self, pose, legs=None):
        """Replay from ``pose`` to the last waypoint (or through ``legs`` waypoints); the end pose."""
        for _ in range(200):
            pose, done = self.begin_leg(pose)
            if done or (legs is not None and self.waypoint >= legs):
                return pose
        raise RuntimeError("the replay of the controller's legs did not end")

    def arrive(self, pose):
        """Arrived at the active target; returns (pose, all waypoints done)."""
        if self.detour is not None:
            self.detour = None
            self.staged = not self.turning
            return pose, False
        self.staged = False
        if self.waypoint >= len(self.waypoints) - 1:
            return pose, True
        self.waypoint += 1
        return pose, False

    def begin_leg(self, pose):
        p = self.p
        x, y, th = pose
        self.landing = False
        first, self.first = self.first, False
        if self.detour is not None and not self.turning and math.hypot(
                self.detour[0] - x, self.detour[1] - y) < 0.5 * p.approach_distance:
            self.detour = None
            self.staged = True
        if self.detour is None:
            turned = self.start_turn(pose)
            if turned is not None:
                return turned
            self.turning = 0.0
        xf, yf, thf, direction = self.target
        dx, dy = xf - x, yf - y
        self.landing = (self.detour is None and not self.turning
                        and self.waypoint < len(self.waypoints) - 1
                        and math.hypot(dx, dy) >= 2.0 * p.approach_distance)
        e_c, e_l = line_offsets(x, y, xf, yf, thf)
        lateral, along = -e_l, -e_c
        heading_off = abs(wrap_angle(th - thf))
        aligned = heading_off <= p.via_heading_tol
        on_line = abs(lateral) < p.line_tol and (aligned or math.hypot(dx, dy) < p.position_tol)
        near = (0.5 if self.staged else 1.0) * p.approach_distance
        if not on_line and self.detour is None and math.hypot(dx, dy) < near:
            side = 1.0 if along <= 0.0 else -1.0
            d = p.approach_distance
            self.detour = (xf - side * d * math.cos(thf), yf - side * d * math.sin(thf), thf, 0)
            return pose, False
        if on_line:
            self.sigma = float(direction) if direction else _sgn(along)
            slide = heading_off <= p.via_heading_tol and abs(along) > p.position_tol
            if slide and first and abs(wrap_angle(th)) > p.heading_lost:
                # the controller's first leg sliding at once on S2: its supervisor reads the
                # desired heading (0 at reset) before the S2 law sets it, and halts for a lost
                # heading until it gives up (stop_reason 3 after 0.1 s)
                self.doubts.append("a first leg that slides at once with the heading more than "
                                   "heading_lost from 0 (the controller stops with 'no progress')")
            if not slide:
                pose = self.pivot(pose, thf, Phase.REACH_S2)
            return self.arrive(self.slide(pose, xf, yf, Phase.STOP_S2))
        bearing = math.atan2(dy, dx)
        if direction:
            self.sigma = float(direction)
        else:
            turns = {s: abs(wrap_angle(bearing + (0.0 if s > 0 else _PI) - th))
                     + abs(wrap_angle(bearing + (0.0 if s > 0 else _PI) - thf)) for s in (1.0, -1.0)}
            self.sigma = 1.0 if turns[1.0] <= turns[-1.0] + 1e-9 else -1.0
        return self.reach_s1(pose)

    def reach_s1(self, pose):
        p = self.p
        x, y, th = pose
        if not self.landing and self.detour is None and self.waypoint < len(self.waypoints) - 1:
            # an intermediate waypoint closer than 2 approach_distance is reached as a final
            # target: past it, a pivot and a creep back; simulated runs strayed 4-5 cm from it
            self.doubts.append("an intermediate waypoint closer than 2 approach_distance")
        psi0 = self.s1_aim(x, y)[0]
        e0 = wrap_angle(psi0 - th)
        wheel = self.sigma * _sgn(e0) * p.b
        # the pivot ends where the heading meets the bearing from the moving CoM: a fixed point
        goal = th + e0
        for _ in range(30):
            end = Pivot(x, y, th, wheel, p.alpha, goal - th).end if goal != th else pose
            psi = self.s1_aim(end[0], end[1])[0]
            step = wrap_angle(psi - goal)
            goal += step
            if abs(step) < 1e-12:
                break
        # (by the turn the controller makes: its error goes to zero without wrapping, past a
        # half turn when the pivot moves the CoM so that the bearing moves away)
        pose = self.pivot(pose, goal, Phase.REACH_S1, wheel, turn=goal - th) if goal != th else pose
        x, y, _ = pose
        psi, xt, yt = self.s1_aim(x, y)
        psi = wrap_angle(psi)
        thf = self.target[2]
        delta = wrap_angle(psi - thf)
        if self.landing:
            pose = self.slide(pose, xt, yt, Phase.SLIDE_S1)
        else:
            y_p = self.final_wheel(psi)
            half = max(-_MAX_HALF_TURN, min(_MAX_HALF_TURN, 0.5 * delta))
            s_pivot = -p.alpha + y_p * math.tan(half)
            pose = self.slide(pose, xt + s_pivot * math.cos(psi), yt + s_pivot * math.sin(psi),
                              Phase.SLIDE_S1)
        # REACH_S2: pivot to the final heading (the wheel _pivot_force picks: sigma sgn(e))
        pose = self.pivot(pose, thf, Phase.REACH_S2)
        xf, yf = self.target[:2]
        lateral = line_offsets(pose[0], pose[1], xf, yf, thf)[1]
        if not self.landing and abs(delta) > _BIG_FINAL_TURN:
            # the pivot start lies -alpha + b tan(Delta / 2) past the target (0.55 m at 150 deg)
            # and the halt before it decides where the pivot lands: a simulated 161 deg turn
            # strayed 0.17 m from the replay
            self.doubts.append(f"a final pivot of {math.degrees(abs(delta)):.0f} deg")
        if abs(lateral) > p.lateral_tol:
            # a final turn beyond 2 _MAX_HALF_TURN lands beside the final line: the controller
            # then corrects (a new leg, the approach point) in ways this replay does not follow
            self.doubts.append(f"the final pivot of {math.degrees(abs(delta)):.0f} deg lands "
                               f"{abs(lateral):.3f} m beside the final line")
        if self.landing:
            return self.arrive(pose)       # landed: halts where it is
        e_c = line_offsets(pose[0], pose[1], xf, yf, thf)[0]
        if abs(e_c) > p.position_tol:
            self.sigma = -_sgn(e_c)
        return self.arrive(self.slide(pose, xf, yf, Phase.STOP_S2))

    def start_turn(self, pose):
        """The turn in place (SmcController._start_turn); None when it does not apply."""
        p = self.p
        x, y, th = pose
        xf, yf, thf, _ = self.target
        e = wrap_angle(thf - th)
        c, s = math.cos(th), math.sin(th)
        going = self.turning != 0.0
        beside = -s * (x - xf) + c * (y - yf)
        if math.hypot(xf - x, yf - y) >= _TURN_RADIUS or abs(beside) >= _TURN_LATERAL \
                or abs(e) <= (p.heading_tol if going else _TURN_MIN):
            return None
        self.turning = _sgn(e)
        shift = -p.alpha - (c * (x - xf) + s * (y - yf))
        if abs(shift) > (_TURN_LATERAL / 2.0 if going else 2.0 * p.position_tol):
            self.detour = (x + shift * c, y + shift * s, th, 0)
            # the leg to it is on its own line: STOP_S2 slides there
            pose = self.slide(pose, x + shift * c, y + shift * s, Phase.STOP_S2)
            return self.arrive(pose)
        # pivots of at most _TURN_STEP about the wheel that keeps the axle midpoint nearest
        goal, wheel = self.next_turn_pivot(pose)
        pose = self.pivot(pose, goal, Phase.REACH_S2, wheel)
        if abs(wrap_angle(thf - pose[2])) < p.heading_tol:
            self.turning = 0.0
            e_c = line_offsets(pose[0], pose[1], xf, yf, thf)[0]
            self.sigma = -_sgn(e_c)
            return self.arrive(self.slide(pose, xf, yf, Phase.STOP_S2))
        return pose, False

    def next_turn_pivot(self, pose):
        p = self.p
        x, y, th = pose
        xf, yf, thf, _ = self.target
        e = wrap_angle(thf - th)
        d = _sgn(e)
        goal = thf if abs(e) <= _TURN_STEP else th + d * _TURN_STEP
        remaining = abs(wrap_angle(thf - goal))
        best = None
        for wheel in (1.0, -1.0):
            y_i = wheel * p.b
            cx = x + (math.cos(th) - math.cos(goal)) * p.alpha - (math.sin(th) - math.sin(goal)) * y_i
            cy = y + (math.sin(th) - math.sin(goal)) * p.alpha + (math.cos(th) - math.cos(goal)) * y_i
            mx, my = cx + p.alpha * math.cos(goal) - xf, cy + p.alpha * math.sin(goal) - yf
            lat = -math.sin(thf) * mx + math.cos(thf) * my
            cost = mx * mx + my * my + 4.0 * lat * lat / (1.0 + remaining)
            if best is None or cost < best[0]:
                best = (cost, wheel)
        self.sigma = best[1] * d
        return th + wrap_angle(goal - th), best[1] * p.b


def predict_path(start, waypoints, params=None, doubts=None):
    """The controller's manoeuvres from ``start`` through ``waypoints`` on an ideal robot.

    Parameters
    ----------
    start : tuple
        ``(x, y, theta)`` [m, m, rad].
    waypoints : sequence of tuple
        ``(x, y, theta, direction)`` as :func:`~mamr_cosim.model.controller.parse_waypoints`
        returns them (radians; direction +1, -1 or 0 = the controller chooses).
    params : ControllerParams, optional
        The controller's parameters (its geometry ``alpha``, ``b`` and its thresholds).
    doubts : list, optional
        Receives the reasons (strings) where the replay is known to part from the controller
        (a final pivot that lands beside the final line, the first leg's heading check).

    Returns
    -------
    list of Pivot and Slide
        In the order the robot makes them.
    """
    replay = _Replay(params if params is not None else ControllerParams(), waypoints)
    replay.run(tuple(float(v) for v in start))
    if doubts is not None:
        doubts.extend(replay.doubts)
    return replay.out


def predict_leg(pose, waypoint, last, params=None, first=False, doubts=None):
    """The primitives of one leg: from ``pose`` to ``waypoint``, a final target or not.

    An intermediate waypoint is reached differently from the final target (the landing on
    it, docs/controller.md); ``last`` says which this is.

    Parameters
    ----------
    pose : tuple
        ``(x, y, theta)`` where the leg begins [m, m, rad].
    waypoint : tuple
        ``(x, y, theta, direction)``.
    last : bool
        Whether it is the final target.
    params : ControllerParams, optional
        The controller's parameters.
    first : bool, optional
        Whether it is the run's first leg (the controller just reset).
    doubts : list, optional
        Receives the reasons (strings) where the replay is known to part from the controller.

    Returns
    -------
    list of Pivot and Slide
    """
    points = [tuple(waypoint)] if last else [tuple(waypoint), tuple(waypoint)]
    replay = _Replay(params if params is not None else ControllerParams(), points)
    replay.first = first
    replay.run(tuple(float(v) for v in pose), legs=None if last else 1)
    if doubts is not None:
        doubts.extend(replay.doubts)
    return replay.out


def arrival_heading(pose, xy, sigma, params=None):
    """Heading of the slide toward ``xy`` after the controller's first pivot from ``pose``.

    The pivot about a braked wheel moves the centre of mass, and it ends where the heading
    meets the bearing (reversed for a backward leg, ``sigma`` -1) from where the centre of
    mass has got to: a fixed point.  A waypoint at ``xy`` with this heading is landed on
    with no final pivot.

    Parameters
    ----------
    pose : tuple
        ``(x, y, theta)`` [m, m, rad].
    xy : tuple
        ``(x, y)`` of the next waypoint [m].
    sigma : float
        +1 forward, -1 backward.
    params : ControllerParams, optional
        The controller's parameters (``alpha``, ``b``).
    """
    p = params if params is not None else ControllerParams()
    x, y, th = pose
    back = 0.0 if sigma > 0.0 else _PI
    e0 = wrap_angle(math.atan2(xy[1] - y, xy[0] - x) + back - th)
    wheel = sigma * _sgn(e0) * p.b
    goal = th + e0
    for _ in range(30):
        ex, ey, _ = Pivot(x, y, th, wheel, p.alpha, goal - th).end
        step = wrap_angle(math.atan2(xy[1] - ey, xy[0] - ex) + back - goal)
        goal += step
        if abs(step) < 1e-12:
            break
    return wrap_angle(goal)


def path_end(start, primitives):
    """Where a list of primitives ends (``start`` when empty).

    Parameters
    ----------
    start : tuple
        ``(x, y, theta)`` before the first primitive.
    primitives : sequence of Pivot and Slide
        The manoeuvres.
    """
    return primitives[-1].end if primitives else tuple(start)


def sample_poses(primitives, step_deg=2.0, step_m=0.01):
    """Poses along the primitives: a pivot every ``step_deg`` at most, a slide every ``step_m``.

    Parameters
    ----------
    primitives : sequence of Pivot and Slide
        The manoeuvres.
    step_deg : float, optional
        Largest heading step in a pivot [deg].
    step_m : float, optional
        Largest step along a slide [m].
    """
    out = []
    for prim in primitives:
        if isinstance(prim, Pivot):
            n = max(1, math.ceil(abs(math.degrees(prim.turn)) / step_deg))
        else:
            n = max(1, math.ceil(prim.length / step_m))
        out.extend(prim.pose(k / n) for k in range(n + 1))
    return out
