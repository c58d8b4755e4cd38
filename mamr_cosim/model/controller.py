"""Sliding mode parking controller of the MAMR (paper Section 3): the loop that ties it together.

Per waypoint (leg) the controller runs the paper's phases in order:

    REACH_S1  pivot about one brake until the heading points at the target
    SLIDE_S1  drive along the frozen line S1, brakes switched by sgn(S1)
    REACH_S2  pivot about one brake to the final heading
    STOP_S2   slide on S2 (brakes by sgn(S2)) under the stopping law
    PARKED    F_d = 0, both brakes on

and the phases of :mod:`~.phases` around them (halts, settles, the turn in place, the
supervisor's recovery and stops, a brake stuck on).  One update:

    estimates (tracker) -> supervisor (stop reasons, guards) -> the phase's step
    (:mod:`~.primitives`: planner geometry + tracker laws) -> stall probe -> fault monitor

Every phase change goes through :meth:`SmcController.go` and the one table of
:mod:`~.phases`.  The state is one :class:`~.state.ControllerState`.  The controller sees
only the measured pose and estimates rates by finite differences over the communication
step.  docs/controller.md explains the choices the paper leaves open.
"""

import math

from . import planner, primitives, supervisor, tracker
from .degraded import BRAKE_OFF_FAULTS, degraded_params, one_brake_halt, usable
from .fault_monitor import FaultMonitor, MonitorParams
from .geometry import wrap_angle  # noqa: F401  (part of this module's interface)
from .movers import tracked_obstacle
from .params import ControllerParams
from .phases import EVENT, PHASE, PHASE_DESCRIPTION, REPORTED, Event, Phase, next_phase  # noqa: F401
from .state import ControllerState
from .stuck_brake import StuckBrakeDriver
from .supervisor import DRIVE_FAULT_STOP, PROBE_FORCE, STOP_REASONS  # noqa: F401
from .waypoints import DEFAULT_TARGET, format_waypoints, parse_waypoints  # noqa: F401

#: the ``fault_time`` output while no fault has been concluded [s]
NO_FAULT_TIME = -1.0
STOP_REASON_DESCRIPTION = "; ".join(f"{k}={v or 'running or parked'}" for k, v in STOP_REASONS.items())
#: phase steps one update may run (a halt's end runs the next phase in the same update)
MAX_STEPS = 6
#: times are taken to the nanosecond: hosts that count time in integer nanoseconds
#: (libcosim) and hosts that add up a float step then make the same decisions
TICKS_PER_SECOND = 1e9
TICK = 1e-9


class SmcController:
    """The parking controller.

    Parameters
    ----------
    params : ControllerParams
        Gains and thresholds.
    waypoints : list of (x, y, theta, direction)
        Targets in order (metres, radians); see :func:`parse_waypoints`.
    monitor_params : MonitorParams, optional
        Thresholds of the fault monitor (default :func:`monitor_params` of ``params``).
    movers : sequence of Circle or Box, optional
        Moving obstacles the supervisor yields to (:mod:`~.yielding`).
    tracked : sequence of TrackedShape, optional
        Tracked movers (:mod:`~.movers`): their shapes; their poses and velocities come
        with every :meth:`update`, and the supervisor yields to them too.
    """

    def __init__(self, params=None, waypoints=(DEFAULT_TARGET + (0,),), monitor_params=None, movers=(),
                 tracked=()):
        self.params = params if params is not None else ControllerParams()
        self.nominal_params = self.params      # self.params may become degraded_params of them
        self.monitor_params = monitor_params
        if not waypoints:
            raise ValueError("the controller needs at least one waypoint")
        self.waypoints = [tuple(w) for w in waypoints]
        self.known_movers = [o for o in movers if o.moving]
        self.tracked = list(tracked)
        self.movers = list(self.known_movers)
        self.reset()

    def reset(self):
        """Back to the start of the first leg, no rate history."""
        p = self.params = self.nominal_params
        state = ControllerState()
        state.adaptation.F_hat = p.F_slide
        state.adaptation.a_hat = p.a_halt
        state.adaptation.F_pivot = [p.F_reach_max, p.F_reach_max]
        state.mode.fault_time = NO_FAULT_TIME
        self._bind(state)
        self.monitor = FaultMonitor(self.monitor_params or monitor_params(p))
        self.stuck = None       # StuckBrakeDriver once a brake is concluded stuck on
        #: the phase changes of the last update, ``(phase, Event, phase entered)`` in order
        self.transitions = []

    def _bind(self, state):
        self.state = state
        self.est, self.laws, self.adapt = state.estimates, state.laws, state.adaptation
        self.leg, self.mode, self.cmd = state.leg, state.mode, state.command

    # ------------------------------------------------------------------ state save/restore
    def get_state(self):
        """All internal state as a dict of plain values (a copy)."""
        state = self.state.to_dict()
        state["monitor"] = self.monitor.get_state()
        state["stuck"] = self.stuck.get_state() if self.stuck else None
        return state

    def set_state(self, state):
        """Restore a dict from :meth:`get_state` (also after a JSON round trip)."""
        self.monitor.set_state(state["monitor"])
        self._bind(ControllerState.from_dict(state))
        self.stuck = None
        if state["stuck"] is not None:
            self.stuck = StuckBrakeDriver(self.mode.fault, self.nominal_params)
            self.stuck.set_state(state["stuck"])
        self.params = degraded_params(self.mode.fault, self.nominal_params)

    # ------------------------------------------------------------------ outputs
    phase = property(lambda self: REPORTED.get(self.mode.phase, self.mode.phase),
                     doc="The ``phase`` output (:data:`~.phases.REPORTED` of the phase).")
    waypoint = property(lambda self: self.mode.waypoint, doc="Index of the active waypoint.")
    parked = property(lambda self: self.mode.parked, doc="Parked at the last waypoint.")
    stop_reason = property(lambda self: self.mode.stop_reason, doc="Key of :data:`STOP_REASONS`.")
    fault = property(lambda self: self.mode.fault, doc="Fault code the monitor concluded (0: none).")
    fault_time = property(lambda self: self.mode.fault_time, doc="When it was concluded [s].")
    F_d = property(lambda self: self.cmd.F_d, doc="Drive force command [N].")
    brake_left = property(lambda self: self.cmd.brake_left, doc="Brake 1 command.")
    brake_right = property(lambda self: self.cmd.brake_right, doc="Brake 2 command.")
    S = property(lambda self: self.cmd.S, doc="Value of the active sliding surface.")
    theta_d = property(lambda self: self.cmd.theta_d, doc="Desired heading [rad].")

    @property
    def target(self):
        """The active target (x, y, theta, direction): the waypoint, or the approach point before it."""
        if self.leg.approach is not None:
            return self.leg.approach
        return self.waypoints[min(self.mode.waypoint, len(self.waypoints) - 1)]

    # ------------------------------------------------------------------ the loop
    def update(self, t, x, y, theta, dt, movers=()):
        """Take the pose measured at time ``t``; set the commands for [t, t + dt].

        ``movers`` are the tracked movers' inputs, ``(x, y, theta, vx, vy)`` each in the
        order of ``tracked`` (missing ones: at the origin, at rest).

        Returns ``(F_d, brake_left, brake_right)``.
        """
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
            raise not_finite(x, y, theta)
        t = round(t * TICKS_PER_SECOND) * TICK
        dt = round(dt * TICKS_PER_SECOND) * TICK
        self.transitions = []
        est = self.est
        est.dt = dt
        est.t = t
        if self.tracked:
            seen = list(movers) + [(0.0,) * 5] * (len(self.tracked) - len(movers))
            self.movers = self.known_movers + [tracked_obstacle(s, v, t)
                                               for s, v in zip(self.tracked, seen, strict=False)]
        tracker.estimate_rates(est, self.laws, x, y, theta, dt, self.params.rate_filter)
        tracker.windowed_rates(est, t, x, y, theta, self.params.stop_window)
        tracker.rest_window(est, t, x, y, theta)
        if self.mode.phase == PHASE.INIT:
            self.begin_leg(EVENT.PLAN, x, y, theta)
        if not supervisor.supervise(self, x, y, theta):
            for _ in range(MAX_STEPS):
                if self.stuck is not None and self.mode.phase != PHASE.PARKED:
                    primitives.stuck_leg(self, t, x, y, theta)     # a brake stuck on: docs/faults.md
                    break
                if primitives.STEPS[self.mode.phase](self, t, x, y, theta):
                    break
        supervisor.probe(self)
        supervisor.watch_faults(self, t, x, y, theta)
        return self.cmd.F_d, self.cmd.brake_left, self.cmd.brake_right

    def go(self, event):
        """Change phase as the table says for ``event``; True when a new primitive begins."""
        phase, fresh = next_phase(self.mode.phase, event)
        if fresh:
            laws, leg = self.laws, self.leg
            laws.e_prev = laws.edot = None
            leg.anchor = None
            laws.e_int = laws.s_int = 0.0
            laws.corr = None
            laws.coast = False
            leg.landed = False
            laws.plan = None
            laws.v_ref = max(0.0, leg.sigma * self.est.u)
        self.mode.arriving = False
        self.transitions.append((self.mode.phase, event, phase))
        self.mode.phase = phase
        return fresh

    def begin_leg(self, event, x, y, th):
        """``event`` leads to planning a leg from ``(x, y, th)``; enter its first phase."""
        self.go(event)
        start = planner.plan_leg(self, x, y, th)
        self.go(start)
        self.leg.pivot = 0.0
        if start == EVENT.START_TURN:
            planner.next_turn_pivot(self, x, y, th)

    # ------------------------------------------------------------------ helpers of the parts
    def set(self, F, left, right, S, theta_d):
        """Set the commands (a halt with one brake dead as :func:`~.degraded.one_brake_halt`)."""
        holding = left and right and F == 0.0
        if not holding:
            self.cmd.hold_since = None
        elif self.cmd.hold_since is None:
            self.cmd.hold_since = self.est.t
        if left and right and F == 0.0 and self.mode.fault in BRAKE_OFF_FAULTS:
            # a halt with one brake: it cannot stop a pivot about its own wheel; the drive can
            p = self.params
            F, left, right = one_brake_halt(self.mode.fault, self.est.u, self.est.om, p)
            F = tracker.modulated(self.laws, self.est.dt, F, p.F_min, p.F_max) if F else 0.0
        cmd = self.cmd
        cmd.F_d, cmd.brake_left, cmd.brake_right, cmd.S = F, left, right, S
        cmd.theta_d = theta_d

    def hold(self, S, theta_d):
        """Both brakes, no force."""
        self.set(0.0, True, True, S, theta_d)

    def stopped(self):
        """Whether the robot is at rest (:func:`~.tracker.stopped`)."""
        return tracker.stopped(self.est, self.params)

    def at_rest(self):
        """Whether the robot is at rest by the test a stop waits for (:func:`~.tracker.at_rest`)."""
        return tracker.at_rest(self.est, self.cmd.hold_since)

    def usable(self, side):
        """Whether the brake on ``side`` (+1 left) can act alone with the fault concluded."""
        return usable(self.mode.fault, side)


def not_finite(x, y, theta):
    """The ValueError naming the first of a measured pose's coordinates that is not finite."""
    name, v = next((n, v) for n, v in (("x", x), ("y", y), ("theta", theta)) if not math.isfinite(v))
    return ValueError(f"measured {name} must be finite (got {v!r})")


def monitor_params(p):
    """The fault monitor's parameters for the controller's :class:`ControllerParams` ``p``.

    The geometry and the drive's force limit are the controller's; the thresholds are the
    monitor's defaults (docs/faults.md).
    """
    return MonitorParams(alpha=p.alpha, b=p.b, F_max=p.F_max)
