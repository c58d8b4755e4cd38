"""The parking controller's state: one declared structure of small parts.

Everything the controller remembers between two updates is a field of one of the
dataclasses below, and :class:`ControllerState` is all of it.  The controller saves and
restores it as it is (``to_dict`` / ``from_dict``, plain values that survive JSON); the
fault monitor and the stuck-brake leg keep their own state beside it.
"""

import dataclasses
from dataclasses import dataclass, field

from .phases import Phase


@dataclass
class Estimates:
    """What the controller knows of the motion: times, the last pose and the rates.

    ``u``, ``om`` are filtered differences of the measured pose; ``v_w``, ``om_w`` the
    speed and yaw rate over the last ``stop_window`` (``window``), robust to noise; ``rest``
    the new poses of the rest test's window (:func:`~.tracker.at_rest`).
    """

    t: float = 0.0                 # time of this update [s]
    dt: float = 0.0                # communication step [s]
    prev_pose: tuple | None = None  # last new pose (x, y, theta)
    u: float = 0.0                 # forward speed [m/s]
    om: float = 0.0                # yaw rate [rad/s]
    fresh: bool = True             # this update brought a new pose (not a held frame)
    held: float = 0.0              # time the same pose has been held [s]
    span: float = 0.0              # time between the last two new poses [s]
    window: list = field(default_factory=list)   # (t, x, y, theta) over the last stop_window
    v_w: float = 0.0               # windowed speed [m/s]
    om_w: float = 0.0              # windowed yaw rate [rad/s]
    rest: list = field(default_factory=list)     # (t, x, y, theta) of the new poses for the rest test


@dataclass
class LawMemory:
    """The control laws' memory (a new primitive clears all but ``impulse`` and ``switched``)."""

    e_prev: float | None = None    # last heading error [rad]
    edot: float | None = None      # last error rate [rad/s]
    e_int: float = 0.0             # integral of the pivot's heading error (clamped) [rad s]
    s_int: float = 0.0             # integral of the sliding law's heading error [rad s]
    v_ref: float = 0.0             # ramped speed reference of the sliding law [m/s]
    coast: bool = False            # the sliding law is on the last stretch before its stop
    plan: tuple | None = None      # (t, d) where a landing leg's last stretch began
    corr: float | None = None      # shift of the final pivot's start for the lateral offset [m]
    impulse: float = 0.0           # sigma-delta remainder of force demands below F_min [N s]
    switched: float = -1.0         # time of the last brake switch of the sliding law [s]


@dataclass
class Adaptation:
    """What the controller learnt of the robot (kept across legs)."""

    F_hat: float = 0.0             # friction compensation, one brake on [N]
    F_hat0: float = 0.0            # the same with both brakes off (rolling resistance) [N]
    a_hat: float = 0.0             # halting deceleration [m/s^2]
    F_pivot: list = field(default_factory=list)   # pivot force cap per wheel (left, right) [N]
    free: bool = False             # free-rolling sliding law: the drive cannot beat one brake
    weak_since: float | None = None   # since when the drive looked too weak [s]
    halt_start: tuple | None = None   # (x, y, v) where the last halt began


@dataclass
class Leg:
    """The plan of the current leg (the planner's output and memory)."""

    sigma: float = 1.0             # direction of travel (+1 forward)
    pivot: float = 0.0             # wheel of the current pivot: +1 left, -1 right, 0 none yet
    anchor: tuple | None = None    # (x, y, heading): that wheel's ground point and the heading when it began
    line: tuple | None = None      # (psi, x, y) of the frozen S1 line
    s_pivot: float = 0.0           # stop position on S1 along its heading axis [m]
    cot: float = 0.0               # stop point shift per lateral offset on S1
    approach: tuple | None = None  # approach point (x, y, theta, 0) before the waypoint
    staged: bool = False           # that approach point was reached: no new one this waypoint
    no_back: bool = False          # a backward slide lost its heading here: slower backward
    landing: bool = False          # the final pivot lands on an intermediate waypoint
    landed: bool = False           # ... and it did: the slide on S2 stops where it is
    turning: float = 0.0           # turning in place: +1 left, -1 right, 0 not
    turn_goal: float = 0.0         # heading goal of the current pivot of that turn [rad]


@dataclass
class Mode:
    """Where the controller is: the phase, the waypoint, counters and the outcome."""

    phase: Phase = Phase.INIT
    waypoint: int = 0
    parked: bool = False
    stop_reason: int = 0           # reported once at rest (STOP_REASONS)
    stopping: int = 0              # a stop reason waiting for the robot to come to rest
    arriving: bool = False         # a halt on S2 accepted: PARKED once at rest (any event ends it)
    hold_until: float = 0.0        # end of the hold at an intermediate waypoint [s]
    replans: int = 0               # supervisor halts so far
    attempts: int = 0              # halts on S2 that did not park, at this waypoint
    slips: int = 0                 # pivot slips so far
    fault: int = 0                 # Fault code the monitor concluded (0: none)
    fault_time: float = -1.0       # when it was concluded [s] (NO_FAULT_TIME: none)
    probe_sign: float = 0.0        # direction of the stall probe while it runs (0: none)
    yield_since: float = -1.0      # when it stopped for a moving obstacle [s] (negative: not waiting)


@dataclass
class Command:
    """The outputs of the last update."""

    F_d: float = 0.0
    brake_left: bool = True
    brake_right: bool = True
    S: float = 0.0
    theta_d: float = 0.0           # desired heading of the active surface [rad]
    hold_since: float | None = None   # since when the commands asked for a hold (both brakes, 0 N) [s]


#: part name -> dataclass, in the order of :class:`ControllerState`
PARTS = {"estimates": Estimates, "laws": LawMemory, "adaptation": Adaptation, "leg": Leg,
         "mode": Mode, "command": Command}

# fields that are tuples (JSON gives them back as lists)
_TUPLES = {"prev_pose", "anchor", "line", "approach", "halt_start", "plan"}


@dataclass
class ControllerState:
    """All of the controller's own state."""

    estimates: Estimates = field(default_factory=Estimates)
    laws: LawMemory = field(default_factory=LawMemory)
    adaptation: Adaptation = field(default_factory=Adaptation)
    leg: Leg = field(default_factory=Leg)
    mode: Mode = field(default_factory=Mode)
    command: Command = field(default_factory=Command)

    def to_dict(self):
        """Plain values (a dict per part), a copy."""
        out = dataclasses.asdict(self)
        out["mode"]["phase"] = int(self.mode.phase)
        return out

    @classmethod
    def from_dict(cls, state):
        """The inverse of :meth:`to_dict`, also after a JSON round trip."""
        parts = {}
        for name, kind in PARTS.items():
            values = dict(state[name])
            for k, v in values.items():
                if k in _TUPLES and v is not None:
                    values[k] = tuple(v)
                elif k in ("window", "rest"):
                    values[k] = [tuple(w) for w in v]
                elif isinstance(v, list):
                    values[k] = list(v)
            parts[name] = kind(**values)
        parts["mode"].phase = Phase(parts["mode"].phase)
        return cls(**parts)
