"""Sliding mode parking controller of the MAMR (paper Section 3).

Per waypoint (leg) the controller runs the paper's phases in order:

    REACH_S1  pivot about one brake until the heading points at the target
    SLIDE_S1  drive along the frozen line S1, brakes switched by sgn(S1)
    REACH_S2  pivot about one brake to the final heading
    STOP_S2   slide on S2 (brakes by sgn(S2)) under the stopping law
    PARKED    F_d = 0, both brakes on

The controller sees only the measured pose and estimates rates by finite
differences over the communication step.  docs/controller.md explains the
choices the paper leaves open (stop point on S1, line of sight, halting).
"""

import enum
import math

from .degraded import (
    BRAKE_OFF_FAULTS,
    DRIVE_FAULTS,
    ONE_BRAKE_REST_RATE,
    at_rest,
    degraded_params,
    one_brake_halt,
    usable_brakes,
)
from .fault_monitor import FaultMonitor, MonitorParams
from .geometry import body_point, line_offsets, wrap_angle
from .params import ControllerParams
from .stuck_brake import BRAKE_ON_FAULTS, StuckBrakeDriver

_PI = math.pi
# the pivot start point diverges as the final turn approaches 180 deg; cap the half turn
_MAX_HALF_TURN = math.radians(80.0)
# a pose held unchanged this long means rest, not a sensor between frames [s]
_HOLD_REST = 0.05
# turning in place (docs/controller.md, "Turning in place"): a target closer than _TURN_RADIUS
# [m], and less than _TURN_LATERAL [m] beside the heading, with a heading change above
# _TURN_MIN is reached by pivots of at most _TURN_STEP about alternating wheels with the axle
# midpoint held on the target
_TURN_RADIUS = 0.2
_TURN_LATERAL = 0.05
_TURN_MIN = math.radians(30.0)
_TURN_STEP = math.radians(10.0)
# above v_max + _OVERSPEED v_guard the sliding law's drive pushes no more (docs/controller.md)
_OVERSPEED = 0.25
# backward cruise speed, as a fraction of v_max, once a backward slide lost its heading
_BACK_SLOW = 0.5
# time constant of the position plan on the last stretch before landing on a waypoint [s]
_PLAN_TIME = 0.2


class Phase(enum.IntEnum):
    """Phase of the parking state machine (the ``phase`` output of the FMU)."""

    INIT = 0
    REACH_S1 = 1
    SLIDE_S1 = 2
    REACH_S2 = 3
    STOP_S2 = 4
    PARKED = 5


PHASE_DESCRIPTION = "; ".join(f"{p.value}={p.name}" for p in Phase)

#: ``stop_reason`` output: why the controller gave up and holds the robot with both brakes
STOP_REASONS = {
    0: "",
    1: "drive too weak for the friction",
    2: "pivot wheel cannot hold",
    3: "no progress",
    4: "drive fault",
}
#: the ``stop_reason`` of a robot braked to rest after its monitor named a drive fault
DRIVE_FAULT_STOP = 4
#: drive force of the probe that resolves an ambiguous stall [N]
PROBE_FORCE = 2.5
#: the ``fault_time`` output while no fault has been concluded [s]
NO_FAULT_TIME = -1.0
STOP_REASON_DESCRIPTION = "; ".join(f"{k}={v or 'running or parked'}" for k, v in STOP_REASONS.items())


def _sgn(v):
    return 1.0 if v >= 0.0 else -1.0


def _clamp(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


_DIRECTIONS = {"": 0, "auto": 0, "f": 1, "fwd": 1, "forward": 1, "+1": 1, "1": 1,
               "b": -1, "back": -1, "backward": -1, "-1": -1}


#: x_f, y_f, theta_f when no waypoints are given: the target of the paper's first experiment
DEFAULT_TARGET = (2.0, 0.0, 0.0)


def parse_waypoints(text):
    """Parse ``"x,y,deg[,dir];..."`` (metres, degrees) into waypoints.

    ``dir`` is ``fwd``, ``back`` or omitted (chosen from where the target lies).
    Returns a list of ``(x, y, theta_rad, direction)`` with direction in {-1, 0, 1}.
    """
    points = []
    for k, item in enumerate(p for p in text.replace(" ", "").split(";") if p):
        parts = item.split(",")
        if len(parts) not in (3, 4):
            raise ValueError(f"waypoint {k + 1} '{item}' must be x,y,deg or x,y,deg,fwd|back")
        try:
            x, y, deg = (float(v) for v in parts[:3])
        except ValueError:
            raise ValueError(f"waypoint {k + 1} '{item}' has a value that is not a number") from None
        if not all(math.isfinite(v) for v in (x, y, deg)):
            raise ValueError(f"waypoint {k + 1} '{item}' must be finite")
        direction = parts[3].lower() if len(parts) == 4 else ""
        if direction not in _DIRECTIONS:
            raise ValueError(f"waypoint {k + 1} direction '{parts[3]}' must be fwd or back")
        points.append((x, y, math.radians(deg), _DIRECTIONS[direction]))
    return points


def format_waypoints(points):
    """Inverse of :func:`parse_waypoints`."""
    names = {0: "", 1: ",fwd", -1: ",back"}
    return ";".join(f"{x:.17g},{y:.17g},{math.degrees(t):.17g}{names[d]}"
                    for x, y, t, d in points)


class SmcController:
    """The parking state machine.

    Parameters
    ----------
    params : ControllerParams
        Gains and thresholds.
    waypoints : list of (x, y, theta, direction)
        Targets in order (metres, radians); see :func:`parse_waypoints`.
    monitor_params : MonitorParams, optional
        Thresholds of the fault monitor (default :func:`monitor_params` of ``params``).
    """

    def __init__(self, params=None, waypoints=(DEFAULT_TARGET + (0,),), monitor_params=None):
        self.params = params if params is not None else ControllerParams()
        self.nominal_params = self.params      # self.params may become degraded_params of them
        self.monitor_params = monitor_params
        if not waypoints:
            raise ValueError("the controller needs at least one waypoint")
        self.waypoints = [tuple(w) for w in waypoints]
        self.reset()

    def reset(self):
        """Back to the start of the first leg, no rate history."""
        self.params = self.nominal_params
        self.phase = Phase.INIT
        self.waypoint = 0
        self.parked = False
        self.stop_reason = 0
        self._stopping = 0     # a stop reason waiting for the robot to come to rest
        self.F_d = 0.0
        self.brake_left = True
        self.brake_right = True
        self.S = 0.0
        self.theta_d = 0.0     # desired heading of the active surface [rad]
        self._prev_pose = None
        self._u = 0.0          # estimated forward speed [m/s]
        self._om = 0.0         # estimated yaw rate [rad/s]
        self._e_prev = None
        self._dt = 0.0
        self._sigma = 1.0      # direction of travel of the leg (+1 forward)
        self._pivot = 0.0      # +1 left brake, -1 right brake
        self._line = None      # (psi, x, y) of the frozen S1 line
        self._s_pivot = 0.0    # stop position on S1 along its heading axis
        self._cot = 0.0        # cot(psi - theta_f): stop point shift per lateral offset
        self._halting = False
        self._hold_until = 0.0
        self._detour = None    # approach point on the final line when the target is too close
        self._staged = False   # that approach point was reached: a closer target needs no new one
        self._no_back = False  # a backward slide lost its heading at this waypoint: slower backward
        self._turning = 0.0    # turning in place toward the final heading: +1 left, -1 right, 0 not
        self._turn_pivot = False  # pivoting (not sliding the axle midpoint back) in that turn
        self._turn_goal = 0.0  # heading goal of the current pivot of the turn in place [rad]
        self._turn_wait = False   # between two pivots of the turn in place: both brakes until stopped
        # adaptation and supervision (docs/controller.md, "Robustness")
        self._t = 0.0
        self._window = []      # (t, x, y, theta) over the last stop_window
        self._F_hat = self.params.F_slide   # adapted friction compensation, one brake on [N]
        self._F_hat0 = 0.0     # the same with both brakes off (rolling resistance) [N]
        self._a_hat = self.params.a_halt    # learned halting deceleration [m/s^2]
        # adapted pivot force cap per wheel (+1 left, -1 right) [N]
        self._F_pivot = [self.params.F_reach_max, self.params.F_reach_max]
        self._anchor = None    # ground point of the pivot wheel when the pivot began
        self._free = False     # free-rolling sliding law (the drive cannot beat one brake)
        self._weak_since = None
        self._halt_start = None   # (x, y, v) when the brakes closed to halt
        self._recover = False  # supervisor: hold both brakes until stopped, then re-plan
        self._settle = False   # pivot slipped: hold both brakes until stopped, then pivot again
        self._replans = 0
        self._attempts = 0     # halts on S2 that did not park, at this waypoint
        self._slips = 0
        self._v_w = 0.0        # windowed speed and yaw rate (noise-robust "stopped")
        self._om_w = 0.0
        self._v_ref = 0.0      # ramped speed reference of the sliding law [m/s]
        self._impulse = 0.0    # sigma-delta remainder of force demands below F_min [N s]
        self._fresh = True     # this update brought a new pose (not a held frame)
        self._held = 0.0       # time the same pose has been held [s]
        self._span = 0.0       # time between the last two new poses [s]
        self._edot = None      # last error rate [rad/s]
        self._switched = -1.0  # time of the last brake switch of the sliding law [s]
        self._e_int = 0.0      # integral of the pivot's heading error (clamped) [rad s]
        self._s_int = 0.0      # integral of the sliding law's heading error [rad s]
        self._corr = None      # shift of the final pivot's start for the lateral offset [m]
        self._coast = False    # rolling free on the last stretch before a stop point
        self._landing = False  # this leg's final pivot lands the CoM on its intermediate waypoint
        self._landed = False   # ... and it did, within the tolerances: halt there, no slide on S2
        self._plan = None      # (t, d) where that leg's last stretch began: its position plan
        # actuator faults (issue 14, docs/faults.md): the monitor beside the control law
        self.fault = 0         # Fault code the monitor concluded (0: none)
        self.fault_time = NO_FAULT_TIME
        self._monitor = FaultMonitor(self.monitor_params or monitor_params(self.params))
        self._stuck_driver = None   # StuckBrakeDriver once a brake is concluded stuck on
        self._stuck_kind = ""       # what the driver asked for last
        self._probe_sign = 0.0      # direction of the stall probe while it runs (0: none)

    # state save/restore (all internal state, plain values)
    def get_state(self):
        """All internal state as a dict of plain values."""
        state = {k: (int(v) if isinstance(v, Phase) else [tuple(w) for w in v] if k == "_window"
                     else list(v) if isinstance(v, list) else v)
                 for k, v in self.__dict__.items()
                 if k not in ("params", "nominal_params", "waypoints", "monitor_params", "_monitor",
                              "_stuck_driver")}
        state["_monitor"] = self._monitor.get_state()
        state["_stuck_driver"] = self._stuck_driver.get_state() if self._stuck_driver else None
        return state

    def set_state(self, state):
        """Restore a dict from :meth:`get_state`."""
        state = dict(state)
        self._monitor.set_state(state.pop("_monitor"))
        stuck = state.pop("_stuck_driver")
        self._stuck_driver = None
        if stuck is not None:
            self._stuck_driver = StuckBrakeDriver(state["fault"], self.nominal_params)
            self._stuck_driver.set_state(stuck)
        for k, v in state.items():
            if k == "_window":
                v = [tuple(w) for w in v]
            elif k == "_F_pivot":
                v = list(v)
            elif isinstance(v, list):
                v = tuple(v)
            setattr(self, k, v)
        self.phase = Phase(self.phase)
        self.params = degraded_params(self.fault, self.nominal_params)

    @property
    def target(self):
        """The active target (x, y, theta, direction): the waypoint, or the approach point before it."""
        if self._detour is not None:
            return self._detour
        return self.waypoints[min(self.waypoint, len(self.waypoints) - 1)]

    def update(self, t, x, y, theta, dt):
        """Take the pose measured at time ``t``; set the commands for [t, t + dt].

        Returns ``(F_d, brake_left, brake_right)``.
        """
        for name, v in (("x", x), ("y", y), ("theta", theta)):
            if not math.isfinite(v):
                raise ValueError(f"measured {name} must be finite (got {v!r})")
        # times to the nanosecond: hosts that count time in integer nanoseconds (libcosim)
        # and hosts that add up a float step then make the same decisions
        t = round(t * 1e9) * 1e-9
        dt = round(dt * 1e9) * 1e-9
        self._dt = dt
        self._t = t
        self._estimate_rates(x, y, theta, dt)
        self._windowed_rates(t, x, y, theta)
        if self.phase == Phase.INIT:
            self._begin_leg(x, y, theta)
        if not self._supervise(x, y, theta):
            for _ in range(6):
                if self._stuck_driver is not None and self.phase != Phase.PARKED:
                    self._stuck_leg(t, x, y, theta)     # a brake stuck on: docs/faults.md
                    break
                handler = _HANDLERS[self.phase]
                if handler(self, t, x, y, theta):
                    break
        if self._monitor.suspects and not self.fault:
            # an ambiguous stall (a dead drive, or the other brake stuck on): both brakes off
            # with a drive force tell them apart (a stuck brake pivots the robot about itself)
            # (gently: a pivot about the stuck wheel must stay below the monitor's spin limit;
            # one direction throughout: the pivot law's demand flips as a stuck brake turns the
            # robot, and a probe pushing to and fro never holds a force the monitor can judge)
            if not self._probe_sign:
                self._probe_sign = _sgn(self.F_d)
            self._set(PROBE_FORCE * self._probe_sign, False, False, self.S, self.theta_d)
        else:
            self._probe_sign = 0.0
        self._watch_faults(t, x, y, theta)
        return self.F_d, self.brake_left, self.brake_right

    @property
    def monitor(self):
        """The :class:`~mamr_cosim.model.fault_monitor.FaultMonitor` beside the control law."""
        return self._monitor

    def _watch_faults(self, t, x, y, th):
        """The monitor takes the measured pose and the commands just set; react to a new fault."""
        code = self._monitor.update(t, x, y, th, self.F_d, self.brake_left, self.brake_right)
        if code != self.fault:
            self.fault, self.fault_time = code, self._monitor.fault_time
            if code in DRIVE_FAULTS:
                self._supervise(x, y, th)      # brake at once, in this step
            self.params = degraded_params(code, self.nominal_params)
            if code in BRAKE_ON_FAULTS and self.phase != Phase.PARKED:
                # one brake stuck on: halt on both, then pivots about it and slides on both
                self._stuck_driver = StuckBrakeDriver(code, self.nominal_params)
                self._recover = True
                self._pivot = 0.0
                self._anchor = None
                self._supervise(x, y, th)
            if code in BRAKE_OFF_FAULTS and self.phase != Phase.PARKED:
                # one brake left: halt, then plan the leg again with every pivot on it
                self._recover = True
                self._pivot = 0.0
                self._anchor = None
                self._supervise(x, y, th)

    # ------------------------------------------------------------------ helpers
    def _estimate_rates(self, x, y, th, dt):
        prev = self._prev_pose
        if prev is not None and (x, y, th) == prev and dt > 0.0:
            # the same pose again: a sensor holding its last frame (frames slower than the
            # step); keep the rates until a new frame, or call it rest after hold_rest
            self._fresh = False
            self._held += dt
            if self._held >= _HOLD_REST:
                self._u = self._om = 0.0
                self._edot = None
            return
        self._prev_pose = (x, y, th)
        span = dt + self._held
        self._held = 0.0
        self._fresh = True
        if prev is None or span <= 0.0:
            return
        px, py, pth = prev
        dth = wrap_angle(th - pth)
        mid = pth + 0.5 * dth
        u = ((x - px) * math.cos(mid) + (y - py) * math.sin(mid)) / span
        om = dth / span
        self._span = span
        tau = self.params.rate_filter
        a = span / (tau + span) if tau > 0.0 else 1.0
        self._u += a * (u - self._u)
        self._om += a * (om - self._om)

    def _windowed_rates(self, t, x, y, th):
        """Speed and yaw rate over the last ``stop_window``: robust to pose noise."""
        w = self._window
        w.append((t, x, y, th))
        span = max(self.params.stop_window, 2.0 * self._dt)
        while len(w) > 2 and w[1][0] <= t - span + 1e-9:
            w.pop(0)
        t0, x0, y0, th0 = w[0]
        T = t - t0
        if T <= 0.0:
            self._v_w = self._om_w = 0.0
            return
        self._v_w = math.hypot(x - x0, y - y0) / T
        self._om_w = wrap_angle(th - th0) / T

    def _supervise(self, x, y, th):
        """Stop reasons and the speed guard; True when it set the commands itself."""
        p = self.params
        if self.stop_reason:
            self._set(0.0, True, True, 0.0, self.theta_d)
            return True
        # the drive lost (or stuck), or the controller gave up: both brakes, no force, and the
        # reason is reported once the robot is at rest (the run ends there: runner.ControllerStop)
        pending = DRIVE_FAULT_STOP if self.fault in DRIVE_FAULTS else self._stopping
        if pending:
            self._set(0.0, True, True, 0.0, self.theta_d)
            if self._stopped() or at_rest(self._monitor):
                self.stop_reason = pending
            return True
        if self.phase == Phase.PARKED:
            return False
        if not self._recover and abs(self._u) > p.v_max + p.v_guard \
                and self._v_w > p.v_max + 0.5 * p.v_guard:
            # running away: halt with both brakes, then plan the leg again from where it stopped
            self._recover = True
            self._replans += 1
        if not self._recover and self.phase in (Phase.REACH_S1, Phase.REACH_S2) \
                and abs(self._om) > p.omega_guard and abs(self._om_w) > 0.5 * p.omega_guard:
            # spinning (a pivot bounded near Kp e_max / Kd = 1 rad/s does not): about a stuck
            # wheel with free rolling nothing else takes the energy out (sliding with a 50 ms
            # step turns faster than that, and recovers)
            self._recover = True
            self._replans += 1
        if not self._recover and self.phase in (Phase.SLIDE_S1, Phase.STOP_S2) and not self._halting \
                and self._stuck_driver is None and abs(wrap_angle(self.theta_d - th)) > p.heading_lost:
            # the sliding law has lost the heading (a light robot on weak brakes spun round):
            # it cannot come back from there; halt and plan the leg again (when it was backward,
            # backward legs at this waypoint cruise slower: backward sliding is yaw-unstable,
            # more so at speed; a forward-only rule parked fewer, its final pivots larger)
            self._recover = True
            self._replans += 1
            self._no_back = self._no_back or self._sigma < 0.0
        if self._recover:
            self._set(0.0, True, True, 0.0, self.theta_d)
            if self._stopped():
                self._recover = False
                if self._replans > p.max_replans:
                    self._give_up(3)
                else:
                    self._begin_leg(x, y, th)
            return True
        return False

    def _give_up(self, reason):
        """Stop for good: both brakes and no force from now, ``stop_reason`` once at rest."""
        self._stopping = reason
        self._set(0.0, True, True, self.S, self.theta_d)

    def _wheel_point(self, x, y, th):
        """Ground point of the pivot wheel (body (alpha, y_p)) for the measured pose."""
        return body_point(x, y, th, self.params.alpha, self._pivot * self.params.b)

    def _check_slip(self, x, y, th):
        """True while the pivot is settling after a slip (both brakes, no drive)."""
        p = self.params
        if self._settle:
            self._set(0.0, True, True, self.S, self.theta_d)
            if self._stopped():
                self._settle = False
                self._pivot = 0.0
                self._anchor = None
                self._e_prev = None
            return True
        if self._pivot == 0.0 or self._anchor is None:
            return False
        px, py = self._wheel_point(x, y, th)
        if math.hypot(px - self._anchor[0], py - self._anchor[1]) > p.slip_dist:
            # the stuck wheel did not hold: a smaller pivot force, after a full stop
            self._slips += 1
            w = 0 if self._pivot > 0.0 else 1
            cap = self._F_pivot
            if max(cap) <= p.F_pivot_min + 1e-9 and self._slips > 8:
                self._give_up(2)
            cap[w] = max(p.F_pivot_min, p.slip_factor * min(cap[w], abs(self.F_d) or cap[w]))
            self._settle = True
            self._set(0.0, True, True, self.S, self.theta_d)
            return True
        return False

    def _error_rate(self, e):
        if not self._fresh and self._edot is not None:
            return self._edot          # no new frame: the last rate
        prev = self._e_prev
        self._e_prev = e
        if prev is None or self._dt <= 0.0 or self._edot is None:
            self._edot = -self._om
        else:
            # filtered as the rates are (rate_filter): a raw difference of a noisy heading
            # over one step is +-0.3 rad/s at 0.1 deg of noise, larger than lambda e
            span = max(self._span, self._dt)
            tau = self.params.rate_filter
            a = span / (tau + span) if tau > 0.0 else 1.0
            self._edot += a * (wrap_angle(e - prev) / span - self._edot)
        return self._edot

    def _slide_rate(self, e):
        """Error rate of the S1 sliding law: in the free-rolling state the monitor's
        least-squares yaw rate (over its window), not the filtered difference over one step.

        Rolling free, a brake engages only when |S| leaves free_band; at a 5 ms step 0.25 deg
        of heading noise put the difference's noise far beyond it, and every engagement of a
        brake the drive cannot beat held a 5.7 kg robot to 0.08 m/s (the time limit at 11 m).
        (On S2, short and final, the one-step rate: with the window there one more manoeuvre
        of examples/robustness.toml missed.)
        """
        edot = self._error_rate(e)     # (always: its filter runs on for when the state ends)
        if self._free and self._monitor.estimate_ready:
            return -self._monitor.omega
        return edot

    def _enter(self, phase):
        self.phase = phase
        self._e_prev = None
        self._edot = None
        self._halting = False
        self._anchor = None
        self._settle = False
        self._e_int = 0.0
        self._s_int = 0.0
        self._corr = None
        self._coast = False
        self._landed = False
        self._plan = None
        self._v_ref = max(0.0, self._sigma * self._u)

    def _stopped(self):
        p = self.params
        return (abs(self._u) < p.v_stop and abs(self._om) < p.rate_tol) or \
            (self._v_w < p.v_stop and abs(self._om_w) < 0.5 * p.rate_tol and
             self._window[-1][0] - self._window[0][0] >= p.stop_window - 1e-9)

    def _pivot_done(self):
        """Whether a pivot within heading_tol has stopped turning.

        With both brakes the halt locks the robot: below ``rate_tol`` is enough.  With one
        brake a pivot about its wheel coasts on (a locked wheel is a frictionless pivot), and
        whatever yaw rate is left when the slide begins keeps turning the robot as it speeds
        up: 0.04 rad/s left 1.6 deg on exp1's S1, to the side the one brake cannot correct.
        So it ends only when the monitor's least-squares yaw rate is below ONE_BRAKE_REST_RATE.
        """
        if self.fault not in BRAKE_OFF_FAULTS:
            return abs(self._om) < self.params.rate_tol
        m = self._monitor
        return (m.estimate_ready and abs(m.omega) < ONE_BRAKE_REST_RATE
                and abs(self._om) < self.params.rate_tol)

    def _usable(self, side):
        """Whether the brake on ``side`` (+1 left = Brake 1, -1 right = Brake 2) can act alone.

        A dead brake cannot; with a brake stuck on only that one can (the other's wheel is
        never the only one held: a pivot is about the stuck wheel).
        """
        if self.fault in BRAKE_ON_FAULTS:
            return (side > 0.0) == (self.fault == BRAKE_ON_FAULTS[0])
        return usable_brakes(self.fault)[0 if side > 0.0 else 1]

    def _set(self, F, left, right, S, theta_d):
        if left and right and F == 0.0 and self.fault in BRAKE_OFF_FAULTS:
            # a halt with one brake: it cannot stop a pivot about its own wheel; the drive can
            F, left, right = one_brake_halt(self.fault, self._u, self._om, self.params)
            F = self._modulated(F, self.params.F_min, self.params.F_max) if F else 0.0
        self.F_d, self.brake_left, self.brake_right, self.S = F, left, right, S
        self.theta_d = theta_d

    def _set_pivot(self, F, S, theta_d):
        if F is None:
            self._set(0.0, True, True, S, theta_d)
        else:
            self._set(F, self._pivot > 0.0, self._pivot < 0.0, S, theta_d)

    def _modulated(self, F, lo, hi):
        """|F| clamped to ``hi``; a demand below ``lo`` (the dead zone) as pulses of ``lo``.

        Sigma-delta modulation: the pulses carry the demanded impulse on average, so a
        small demand is neither amplified to ``lo`` (a limit cycle at a large step) nor lost.
        """
        if abs(F) >= lo:
            self._impulse = 0.0
            return _clamp(F, -hi, hi)
        h = self._dt if self._dt > 0.0 else 1.0
        self._impulse += F * h
        if abs(self._impulse) >= 0.5 * lo * h:
            out = lo if self._impulse > 0.0 else -lo
            self._impulse -= out * h
            return out
        return 0.0

    def _bounded(self, F, lo, hi):
        mag = _clamp(abs(F), lo, hi)
        return mag if F >= 0.0 else -mag

    def _begin_leg(self, x, y, th):
        p = self.params
        self._landing = False
        if self._stuck_driver is not None:
            self._stuck_driver.replan()
            self._stuck_kind = ""
            self._enter(Phase.REACH_S1)
            self._pivot = 0.0
            return
        if self._detour is not None and not self._turning and math.hypot(
                self._detour[0] - x, self._detour[1] - y) < 0.5 * p.approach_distance:
            # the approach point is a staging point: near it the leg goes to the waypoint (a
            # bearing to a point a few cm away swings round as the pivot moves the CoM)
            self._detour = None
            self._staged = True
        if self._detour is None:
            # (not with a failed actuator: the degraded modes plan their own legs)
            if not self.fault and self._start_turn(x, y, th):
                return
            self._turning = 0.0
        xf, yf, thf, direction = self.target
        dx, dy = xf - x, yf - y
        # an intermediate waypoint far enough away is reached by landing the final pivot on it
        # (a closer one as a final target is: the approach logic below plans those)
        self._landing = (self._detour is None and not self._turning
                         and self.waypoint < len(self.waypoints) - 1
                         and math.hypot(dx, dy) >= 2.0 * p.approach_distance)
        e_c, e_l = line_offsets(x, y, xf, yf, thf)
        lateral, along = -e_l, -e_c        # of the target from the robot
        heading_off = abs(wrap_angle(th - thf))
        aligned = heading_off <= p.via_heading_tol
        on_line = abs(lateral) < p.line_tol and (aligned or math.hypot(dx, dy) < p.position_tol)
        # (from the approach point, half that: the target is approach_distance away there, and
        # a leg that began a hair inside it went to a new approach point at the same place)
        near = (0.5 if self._staged else 1.0) * p.approach_distance
        if not on_line and self._detour is None and math.hypot(dx, dy) < near:
            # too close for S1 (pivoting would swing the bearing round): first go to a point on
            # the final line, approach_distance from the target on the robot's side, then in
            side = 1.0 if along <= 0.0 else -1.0
            d = p.approach_distance
            self._detour = (xf - side * d * math.cos(thf), yf - side * d * math.sin(thf), thf, 0)
            self._begin_leg(x, y, th)
            return
        if on_line:
            # already on the final line (paper: "it only uses S2")
            self._sigma = float(direction) if direction else _sgn(along)
            # aligned within the parking tolerance: slide at once (the S2 law trims the
            # heading on the way); a pivot of a few tenths of a degree first would shift
            # the whole leg in time by a hair-trigger decision on heading_tol
            # (with one brake, through the pivot: it ends only once the yaw has stopped, and a
            # slide begun at 0.05 rad/s turned the robot 4 deg in 0.4 m to the side that brake
            # cannot correct)
            slide = heading_off <= p.via_heading_tol and abs(along) > p.position_tol \
                and self.fault not in BRAKE_OFF_FAULTS
            self._enter(Phase.STOP_S2 if slide else Phase.REACH_S2)
        else:
            bearing = math.atan2(dy, dx)
            if direction:
                self._sigma = float(direction)
            else:
                # drive the way that needs the least pivoting, now and at the final turn
                turns = {s: abs(wrap_angle(bearing + (0.0 if s > 0 else _PI) - th))
                         + abs(wrap_angle(bearing + (0.0 if s > 0 else _PI) - thf)) for s in (1.0, -1.0)}
                self._sigma = 1.0 if turns[1.0] <= turns[-1.0] + 1e-9 else -1.0
            self._enter(Phase.REACH_S1)
        self._pivot = 0.0

    def _start_turn(self, x, y, th):
        """Turn in place when the target is within _TURN_RADIUS and the heading far off.

        The axle midpoint ``M = C + R(theta) (alpha, 0)`` never moves sideways, so the CoM
        cannot turn in place; the closest a one-way turn stays is with ``M`` on the target
        (the CoM ``-alpha`` ahead of it).  First a straight slide puts ``M`` on the target
        along the heading, then pivots of at most _TURN_STEP on alternating wheels (each
        chosen so that ``M`` stays nearest the target) turn to the final heading, and S2
        slides the CoM back onto the target.  True when it took the leg over.
        """
        p = self.params
        xf, yf, thf, _ = self.target
        e = wrap_angle(thf - th)
        c, s = math.cos(th), math.sin(th)
        going = self._turning != 0.0      # a turn under way goes on down to heading_tol
        # the axle midpoint can be put on the target only along the heading: the offset
        # beside it must be small (a turn about a point beside the target ends beside the line)
        beside = -s * (x - xf) + c * (y - yf)
        if math.hypot(xf - x, yf - y) >= _TURN_RADIUS or abs(beside) >= _TURN_LATERAL \
                or abs(e) <= (p.heading_tol if going else _TURN_MIN):
            return False
        self._turning = _sgn(e)
        self._turn_pivot = False
        shift = -p.alpha - (c * (x - xf) + s * (y - yf))
        # between pivots the midpoint is slid back only when it strayed (one wheel left to
        # pivot on, after a slip, moves it the same way at every pivot)
        if abs(shift) > (_TURN_LATERAL / 2.0 if going else 2.0 * p.position_tol):
            # a straight slide on the current heading (a detour target on its own line)
            self._detour = (x + shift * c, y + shift * s, th, 0)
            # its desired heading is the current one (the supervisor's heading_lost check
            # reads theta_d before the STOP_S2 law sets it)
            self.theta_d = th
            self._begin_leg(x, y, th)
            return True
        self._turn_pivot = True
        self._enter(Phase.REACH_S2)
        self._next_turn_pivot(x, y, th)
        return True

    def _next_turn_pivot(self, x, y, th):
        """Plan the next pivot of the turn in place: its heading goal and its wheel."""
        p = self.params
        xf, yf, thf, _ = self.target
        e = wrap_angle(thf - th)
        d = _sgn(e)
        goal = thf if abs(e) <= _TURN_STEP else th + d * _TURN_STEP
        remaining = abs(wrap_angle(thf - goal))
        best = None
        for wheel in (1.0, -1.0):
            # C' = C + (R(theta) - R(goal)) a_i about the wheel at a_i = (alpha, wheel b)
            y_i = wheel * p.b
            cx = x + (math.cos(th) - math.cos(goal)) * p.alpha - (math.sin(th) - math.sin(goal)) * y_i
            cy = y + (math.sin(th) - math.sin(goal)) * p.alpha + (math.cos(th) - math.cos(goal)) * y_i
            mx, my = cx + p.alpha * math.cos(goal) - xf, cy + p.alpha * math.sin(goal) - yf
            lat = -math.sin(thf) * mx + math.cos(thf) * my
            # the lateral error from the final line matters more as the turn nears its end
            cost = mx * mx + my * my + 4.0 * lat * lat / (1.0 + remaining)
            if best is None or cost < best[0]:
                best = (cost, wheel)
        self._turn_goal = wrap_angle(goal)
        self._sigma = best[1] * d      # forward about the left wheel turns left (pivot = sigma sgn e)
        self._pivot = 0.0
        self._anchor = None
        self._e_prev = None
        self._edot = None
        self._e_int = 0.0
        self._turn_wait = False

    def _turn_in_place(self, t, x, y, th):
        """One step of the turn in place (phase REACH_S2); False once it hands over to STOP_S2."""
        p = self.params
        thf = self.target[2]
        if self._turn_wait:
            self._set(0.0, True, True, 0.0, self._turn_goal)
            if not self._stopped():
                return True
            self._turn_wait = False
            if abs(wrap_angle(thf - th)) < p.heading_tol:
                self._turning = 0.0
                self._turn_pivot = False
                xf, yf = self.target[:2]
                e_c = line_offsets(x, y, xf, yf, thf)[0]
                self._sigma = -_sgn(e_c)
                self._enter(Phase.STOP_S2)
                return False
            # the next pivot, or first a slide that puts the axle midpoint back on the target
            self._begin_leg(x, y, th)
            return False
        e = wrap_angle(self._turn_goal - th)
        edot = self._error_rate(e)
        if self._check_slip(x, y, th):
            return True
        last = self._turn_goal == wrap_angle(thf)
        # intermediate pivots end within via_heading_tol: the next one is planned from the
        # heading reached, so their errors do not add up
        if abs(e) < (p.heading_tol if last else p.via_heading_tol) and abs(self._om) < p.rate_tol:
            self._turn_wait = True
            self._set(0.0, True, True, 0.0, self._turn_goal)
            return True
        self._set_pivot(self._pivot_force(e, edot), edot + p.lambda2 * e, self._turn_goal)
        return True

    def _pivot_force(self, e, edot):
        p = self.params
        if self._pivot == 0.0:
            self._pivot = self._sigma * _sgn(e)
            mine, other = self._F_pivot if self._pivot > 0.0 else self._F_pivot[::-1]
            if mine < p.slip_factor * other - 1e-9 or not self._usable(self._pivot):
                # that wheel slipped before, or its brake is dead: pivot on the other one,
                # force reversed (the same turn)
                self._pivot = -self._pivot
            self._anchor = self._wheel_point(*self._prev_pose)
        if abs(e) < p.heading_tol and self.fault not in BRAKE_OFF_FAULTS:
            return None     # within tolerance: both brakes stop the turn
        # theta'' = y_p F_d / I_p: the PD's sign follows the pivot side; saturating e bounds
        # the pivot rate near Kp e_max / Kd, so the stuck wheel holds against centripetal force
        e_sat = _clamp(e, -p.pivot_error_max, p.pivot_error_max)
        # integral action on the last degrees (the error clamped to pivot_band): rolling
        # resistance and the drive's dead zone otherwise hold the pivot a degree or two short
        if self._dt > 0.0 and p.pivot_integral_time > 0.0:
            lim = p.F_min / p.Kp * p.pivot_integral_time
            self._e_int = _clamp(self._e_int + _clamp(e, -p.pivot_band, p.pivot_band) * self._dt, -lim, lim)
        F = self._pivot * (p.Kp * (e_sat + self._e_int / p.pivot_integral_time) + p.Kd * edot)
        cap = self._F_pivot[0 if self._pivot > 0.0 else 1]
        return self._modulated(F, min(p.F_min, cap), min(p.F_reach_max, cap))

    def _surface(self, e, edot, lam):
        """Sliding surface with integral action: S = de/dt + lambda (e + (1/T) int e dt).

        Switched brakes of unequal friction, with their delays, limit-cycle around the
        surface: the mean of sgn(S) then balances the two wheels' yaw moments, not the
        heading error, and a worn wheel leaves a standing heading error of several
        degrees.  The integral (bounded by ``slide_integral_max``) removes it.
        """
        p = self.params
        if self._dt > 0.0 and not self._halting and not self._coast:
            # (not while rolling free to the stop point: no brake acts there but a heading
            # error beyond free_band, and an integral winding up would trip it)
            lim = p.slide_integral_max * p.slide_integral_time
            self._s_int = _clamp(self._s_int + e * self._dt, -lim, lim)
        return edot + lam * (e + self._s_int / p.slide_integral_time)

    def _drive(self, dist, S, theta_d):
        """Sliding along a surface toward a stop point ``dist`` ahead."""
        p = self.params
        sigma = self._sigma
        v = sigma * self._u
        h = self._dt
        if not self._halting and dist - max(v, 0.0) * (v / (2.0 * self._a_hat) + h) <= p.halt_margin:
            self._halting = True
            self._halt_start = (self._prev_pose[0], self._prev_pose[1], v)
        if self._halting:
            self._set(0.0, True, True, S, theta_d)
            if not self._stopped():
                return False
            self._learn_halt()
            return True
        # the paper's stopping law as a speed loop: v_ref = K1 d / K2 capped at the cruise
        # speed, the friction compensation adapted by integral action instead of F_slide
        # on the last stretch v_ref does not fall below v_coast: the robot arrives at a speed
        # the loop holds (not one left by the last brake pulse, which a coast would keep until
        # the halt, so that the whole rest of the run shifted in time with it)
        v_law = max(dist, 0.0) * p.K1 / p.K2
        v_top = _BACK_SLOW * p.v_max if self._no_back and sigma < 0.0 else p.v_max
        self._coast = v_law < p.v_coast
        if self._coast and self._landing and self.phase == Phase.SLIDE_S1:
            # the last stretch before the pivot that lands on an intermediate waypoint follows
            # a position plan at v_coast from where it began: the next leg starts when this one
            # ends, and a speed loop keeps the distance each brake pulse loses (0.04 s at 0.1 m/s
            # for 4 mm, 20 mm at 0.5 m/s on the next leg)
            if self._plan is None:
                self._plan = (self._t, dist)
            t_c, d_c = self._plan
            d_plan = max(d_c - p.v_coast * (self._t - t_c), 0.0)
            v_law = _clamp(p.v_coast + (dist - d_plan) / _PLAN_TIME, 0.5 * p.v_coast, 1.5 * p.v_coast)
            v_ref = min(v_law, v_top, self._v_ref + p.a_ramp * h)
        else:
            v_ref = min(max(v_law, p.v_coast), v_top, self._v_ref + p.a_ramp * h)
        self._v_ref = v_ref
        K2 = min(p.K2, 1.2 / h) if h > 0.0 else p.K2    # a loop gain the step can carry (m >= 2 kg)
        one_brake = self.fault in BRAKE_OFF_FAULTS
        if self._free or self._coast or one_brake:
            # third state: both brakes off unless the heading needs a brake (|S| > free_band);
            # always on the last stretch before the stop point, where one brake would stick
            # and turn each drive pulse into a pivot.  A brake also engages while the robot is
            # faster than v_ref + v_band: free rolling keeps whatever speed the robot had, and
            # the time to the halt with it
            # (not with one brake: it would yaw the robot toward itself; the drive slows it)
            on = abs(S) > p.free_band or (v > v_ref + p.v_band and not one_brake)
            left = on and ((S >= 0.0) if sigma > 0.0 else (S < 0.0))
            right = on and not left
        else:
            left = (S >= 0.0) if sigma > 0.0 else (S < 0.0)
            right = not left
        # a dead brake is never called on: free rolling instead
        left, right = left and self._usable(1.0), right and self._usable(-1.0)
        if (left and not self.brake_left) or (right and not self.brake_right):
            # engaging a brake: only brake_dwell after the last engagement, so that a
            # solenoid's release delay does not put both brakes on at every switch
            if self._t - self._switched < p.brake_dwell - 1e-9:
                left, right = self.brake_left and left, self.brake_right and right
                if not (left or right) and not self._free:
                    left, right = self.brake_left, self.brake_right
            else:
                self._switched = self._t
        # one friction compensation per brake state (one brake on / both off), each adapted
        # by integral action while that state is commanded
        one = left or right
        F_hat = self._F_hat if one else self._F_hat0
        err = v_ref - v
        F_des = F_hat + K2 * err
        if h > 0.0:
            F_hat = _clamp(F_hat + K2 / p.adapt_time * err * h, 0.0, p.F_max)
            if one:
                self._F_hat = F_hat
            else:
                self._F_hat0 = F_hat
        if v > p.v_max + _OVERSPEED * p.v_guard:
            # above cruise the drive pushes no more: one compensation for two wheels of unequal
            # friction (0.97 against 0.25) drove the robot on the weaker brake to 0.8 m/s
            F_des = min(F_des, 0.0)
        self._watch_drive(v, v_ref)
        F = self._modulated(F_des if one_brake and not one else max(F_des, 0.0), p.F_min, p.F_max)
        self._set(sigma * F, left, right, S, theta_d)
        return False

    def _watch_drive(self, v, v_ref):
        """Switch to the free-rolling law when the drive cannot beat one brake's friction."""
        p = self.params
        if self._free:
            return
        if self._F_hat >= 0.97 * p.F_max and v < 0.5 * v_ref:
            if self._weak_since is None:
                self._weak_since = self._t
            elif self._t - self._weak_since >= p.adapt_time:
                self._free = True
        else:
            self._weak_since = None

    def _learn_halt(self):
        """Deceleration of the halt just finished (delays included), for the next prediction."""
        if self._halt_start is None:
            return
        x0, y0, v0 = self._halt_start
        self._halt_start = None
        d = math.hypot(self._prev_pose[0] - x0, self._prev_pose[1] - y0)
        # only from a halt at speed: from v_coast the distance is mostly the delays (brakes,
        # latency, the step), linear in v, and as a deceleration it made the next halt from
        # 0.5 m/s come 0.28 m early
        if v0 > 3.0 * self.params.v_coast and d > 1e-3:
            self._a_hat = _clamp(v0 * v0 / (2.0 * d), 0.3, 3.0 * self.params.a_halt)

    # ------------------------------------------------------------------ phases
    def _stuck_leg(self, t, x, y, th):
        """A brake stuck on: the commands :class:`~.stuck_brake.StuckBrakeDriver` asks for."""
        p = self.params
        d = self._stuck_driver
        kind, F, heading = d.update(t, x, y, th, self._u, self._stopped(), self._dt, self.target)
        phase = {"pivot": Phase.REACH_S2 if d.stage == "final" else Phase.REACH_S1,
                 "launch": Phase.SLIDE_S1, "drive": Phase.SLIDE_S1, "halt": Phase.SLIDE_S1}.get(kind)
        if kind != self._stuck_kind or (phase is not None and phase != self.phase):
            if phase is not None and (phase != self.phase or kind == "pivot"):
                self._enter(phase)
                self._pivot = 0.0
            self._stuck_kind = kind
        side = 1.0 if self.fault == BRAKE_ON_FAULTS[0] else -1.0
        if kind == "pivot":
            e = wrap_angle(heading - th)
            edot = self._error_rate(e)
            if self._check_slip(x, y, th):
                return
            self._set_pivot(self._pivot_force(e, edot), edot + p.lambda1 * e, heading)
        elif kind == "launch":
            self._set(F, side > 0.0, side < 0.0, 0.0, heading)
        elif kind == "drive":
            # on both brakes the robot slides straight (equal wheels) or curves toward the
            # stronger one; the stuck brake alone yaws it toward the stuck wheel: used where the
            # sliding surface asks for that turn (the other way nothing turns it: docs/faults.md)
            e = wrap_angle(heading - th)
            S = self._surface(e, self._error_rate(e), p.lambda1)
            alone = side * S > p.free_band
            self._set(0.5 * F if alone else F, side > 0.0 or not alone, side < 0.0 or not alone, S, heading)
        elif kind == "parked":
            self._set(0.0, True, True, 0.0, self.target[2])
            self._arrive(t)
        else:
            self._set(0.0, True, True, 0.0, self.theta_d)
            if kind == "no progress":
                self._give_up(3)
            elif kind == "too weak":
                self._give_up(1)

    def _final_wheel(self, psi):
        """Body y of the wheel the final pivot from heading ``psi`` to the target's turns about."""
        p = self.params
        y_p = -self._sigma * p.b * _sgn(wrap_angle(psi - self.target[2]))
        return -y_p if not self._usable(_sgn(y_p)) else y_p   # one brake left: the pivot is on it

    def _landing_point(self, psi):
        """Where the final pivot from heading ``psi`` must start to land the CoM on the target.

        A pivot about the wheel at body ``a`` turns the robot rigidly about its ground point:
        from ``(C1, psi)`` to ``theta_f`` the CoM ends at ``C1 + (R(psi) - R(theta_f)) a``.
        """
        p = self.params
        xf, yf, thf, _ = self.target
        ax, ay = p.alpha, self._final_wheel(psi)
        dx = (math.cos(psi) - math.cos(thf)) * ax - (math.sin(psi) - math.sin(thf)) * ay
        dy = (math.sin(psi) - math.sin(thf)) * ax + (math.cos(psi) - math.cos(thf)) * ay
        return xf - dx, yf - dy

    def _s1_aim(self, x, y):
        """Heading of the S1 line from ``(x, y)`` and the point it runs to (target or landing point)."""
        xf, yf = self.target[:2]
        back = 0.0 if self._sigma > 0.0 else _PI
        psi = math.atan2(yf - y, xf - x) + back
        if not self._landing:
            return psi, xf, yf
        for _ in range(4):      # the landing point moves little with psi: a few fixed-point steps
            px, py = self._landing_point(psi)
            psi = math.atan2(py - y, px - x) + back
        return psi, px, py

    def _reach_s1(self, t, x, y, th):
        p = self.params
        thf = self.target[2]
        psi = self._s1_aim(x, y)[0]
        e = wrap_angle(psi - th)
        edot = self._error_rate(e)
        if self._check_slip(x, y, th):
            return True
        if abs(e) < p.heading_tol and self._pivot_done():
            psi = wrap_angle(psi)
            delta = wrap_angle(psi - thf)
            if self._landing:
                # an intermediate waypoint: the S1 line runs to where the final pivot starts
                # so that it lands the CoM on the waypoint (no creep back to it on S2)
                self._line = (psi,) + self._landing_point(psi)
                self._s_pivot = 0.0
                self._cot = 0.0
                self._enter(Phase.SLIDE_S1)
                return False
            xf, yf = self.target[:2]
            self._line = (psi, xf, yf)
            # CoM lands on the final line after pivoting about the wheel at y_p
            y_p = self._final_wheel(psi)
            half = max(-_MAX_HALF_TURN, min(_MAX_HALF_TURN, 0.5 * delta))
            self._s_pivot = -p.alpha + y_p * math.tan(half)
            # a lateral offset l from S1 lands the CoM l cos(Delta) off the final line; moving
            # the stop point by -l cot(Delta) compensates (bounded where Delta is small)
            self._cot = math.cos(delta) / max(abs(math.sin(delta)), 1e-6) * _sgn(math.sin(delta))
            self._enter(Phase.SLIDE_S1)
            return False
        self._set_pivot(self._pivot_force(e, edot), edot + p.lambda1 * e, wrap_angle(psi))
        return True

    def _slide_s1(self, t, x, y, th):
        p = self.params
        psi, xt, yt = self._line
        c, s = math.cos(psi), math.sin(psi)
        rx, ry = x - xt, y - yt
        along = c * rx + s * ry
        lateral = -s * rx + c * ry
        theta_d = wrap_angle(psi - self._sigma * math.atan(lateral / p.lookahead))
        e = wrap_angle(theta_d - th)
        S = self._surface(e, self._slide_rate(e), p.lambda1)
        corr = _clamp(lateral * self._cot, -p.pivot_shift_max, p.pivot_shift_max)
        if self._sigma * (self._s_pivot - corr - along) * p.K1 < p.v_coast * p.K2:
            # the last stretch rolls free, its heading held only within free_band: the shift
            # is kept from where it began (else a few tenths of a degree of heading there
            # move the halt, times cot(Delta), and the rest of the run in time)
            corr = self._corr if self._corr is not None else corr
        self._corr = corr
        if self._drive(self._sigma * (self._s_pivot - corr - along), S, theta_d):
            self._enter(Phase.REACH_S2)
            self._pivot = 0.0
            return False
        return True

    def _reach_s2(self, t, x, y, th):
        p = self.params
        if self._turning and self._turn_pivot:
            return self._turn_in_place(t, x, y, th)
        e = wrap_angle(self.target[2] - th)
        edot = self._error_rate(e)
        if self._check_slip(x, y, th):
            return True
        if abs(e) < p.heading_tol and self._pivot_done():
            xf, yf, thf, _ = self.target
            e_c, lateral = line_offsets(x, y, xf, yf, thf)
            self._sigma = -_sgn(e_c) if abs(e_c) > p.position_tol else self._sigma
            self._enter(Phase.STOP_S2)
            # the pivot landed on the intermediate waypoint: halt where it is (a creep of a few
            # millimetres at v_coast would turn the landing's scatter into the next leg's time)
            self._landed = self._landing and abs(e_c) <= p.position_tol and abs(lateral) <= p.lateral_tol
            return False
        self._set_pivot(self._pivot_force(e, edot), edot + p.lambda2 * e, self.target[2])
        return True

    def _stop_s2(self, t, x, y, th):
        p = self.params
        xf, yf, thf, _ = self.target
        e_c, lateral = line_offsets(x, y, xf, yf, thf)
        # line of sight on the final line, blended out continuously over the last
        # approach_distance so that the robot arrives with the final heading
        d0 = 0.25 * p.approach_distance
        w = _clamp((abs(e_c) - d0) / d0, 0.0, 1.0)
        theta_d = wrap_angle(thf - w * self._sigma * math.atan(lateral / min(p.lookahead, 2.0 * d0)))
        e_d = wrap_angle(theta_d - th)
        edot = self._error_rate(e_d)
        S = self._surface(e_d, edot, p.lambda2)
        if not self._drive(0.0 if self._landed else -self._sigma * e_c, S, theta_d):
            return True
        # halted: accept, correct the heading, start the leg again from here, or slide again
        e = wrap_angle(thf - th)
        via = self._detour is None and self.waypoint < len(self.waypoints) - 1
        if self._detour is not None and not self._turning:
            # an approach point needs no precision: the leg from it plans from where it halted
            self._arrive(t)
            return False
        # (the distance too, from the poses of the last stop_window at rest: lateral_tol and
        # position_tol together reach 20.6 mm at the corner, and with 0.9 mm of noise one
        # frame's luck parked a sweep robot 20.5 mm off)
        w = self._window
        mx, my = sum(q[1] for q in w) / len(w), sum(q[2] for q in w) / len(w)
        accept = (abs(e) <= (p.via_heading_tol if via else p.park_heading_tol)
                  and abs(lateral) <= p.lateral_tol and abs(e_c) <= p.position_tol
                  and math.hypot(mx - xf, my - yf) <= p.lateral_tol)
        if not accept:
            # a bounded number of corrections per waypoint, then a reasoned stop (the robot
            # at rest, both brakes) instead of re-approaching until the time limit
            self._attempts += 1
            if self._attempts > p.max_attempts:
                self._give_up(3)
                self._set(0.0, True, True, S, theta_d)
                return True
        if abs(e) > (p.via_heading_tol if via else p.park_heading_tol):
            self._enter(Phase.REACH_S2)
            self._pivot = 0.0
        elif abs(lateral) > p.lateral_tol:
            self._begin_leg(x, y, th)
        elif abs(e_c) > p.position_tol:
            self._sigma = -_sgn(e_c)
            self._enter(Phase.STOP_S2)
        elif not accept:
            self._begin_leg(x, y, th)     # within both, but too far at the corner
        else:
            self._arrive(t)
        return False

    def _arrive(self, t):
        if self._detour is not None:
            self._detour = None
            self._staged = not self._turning
            self._begin_leg(*self._prev_pose)
            return
        self._attempts = 0
        self._staged = False
        self._no_back = False
        self._enter(Phase.PARKED)
        if self.waypoint >= len(self.waypoints) - 1:
            self.parked = True
        self._hold_until = t + self.params.hold_time

    def _parked(self, t, x, y, th):
        self._set(0.0, True, True, 0.0, self.target[2])
        if not self.parked and t >= self._hold_until - 1e-12:
            self.waypoint += 1
            self._begin_leg(x, y, th)
            return False
        return True


def monitor_params(p):
    """The fault monitor's parameters for the controller's :class:`ControllerParams` ``p``.

    The geometry and the drive's force limit are the controller's; the thresholds are the
    monitor's defaults (docs/faults.md).
    """
    return MonitorParams(alpha=p.alpha, b=p.b, F_max=p.F_max)


def controller_from_settings(gains, waypoints="", target=DEFAULT_TARGET):
    """The controller as the FMU parameters describe it (shared by the FMU and the in-process unit).

    Parameters
    ----------
    gains : dict
        Fields of :class:`ControllerParams` by name.
    waypoints : str
        A waypoint string (:func:`parse_waypoints`); when not blank it replaces ``target``.
    target : tuple
        ``(x_f, y_f, theta_f)`` in metres and radians.
    """
    text = str(waypoints or "")
    points = parse_waypoints(text) if text.strip() else [tuple(float(v) for v in target) + (0,)]
    return SmcController(ControllerParams(**{k: float(v) for k, v in gains.items()}), points)


_HANDLERS = {
    Phase.REACH_S1: SmcController._reach_s1,
    Phase.SLIDE_S1: SmcController._slide_s1,
    Phase.REACH_S2: SmcController._reach_s2,
    Phase.STOP_S2: SmcController._stop_s2,
    Phase.PARKED: SmcController._parked,
}
