"""Parameters of the MAMR plant and of the SMC controller (PHYSICS.md defaults)."""

import enum
import math
from dataclasses import dataclass, fields

# a per-wheel friction coefficient with this value takes the common mu_k or mu_s
UNSET = -1.0


class ParameterError(ValueError):
    """A model or controller parameter has a value the model cannot use."""


def check_value(name, value, ok, what):
    """Raise :class:`ParameterError` unless ``value`` is a finite number for which ``ok`` holds."""
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ParameterError(f"parameter {name} must be a finite number (got {value!r})")
    if not ok(value):
        raise ParameterError(f"parameter {name} must be {what} (got {value!r})")


#: the actuator faults the plant can have (parameter ``fault``); a fault's Integer code
#: (the fault monitor's ``fault`` output) is its index here: see :class:`Fault`
FAULTS = ("none", "brake_1_off", "brake_2_off", "brake_1_on", "brake_2_on", "drive_off", "drive_stuck")

#: the Integer enumeration of :data:`FAULTS`: NONE = 0, BRAKE_1_OFF = 1, BRAKE_2_OFF = 2,
#: BRAKE_1_ON = 3, BRAKE_2_ON = 4, DRIVE_OFF = 5, DRIVE_STUCK = 6
Fault = enum.IntEnum("Fault", [(name.upper(), code) for code, name in enumerate(FAULTS)])
Fault.__doc__ = "Actuator fault codes: the index of the fault's name in FAULTS."

#: one line naming each code, for an FMU variable's description
FAULT_DESCRIPTION = "; ".join(f"{f.value}={FAULTS[f.value]}" for f in Fault)


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the robot.

    Parameters
    ----------
    m : float
        Total mass [kg].
    I : float
        Yaw inertia about the centre of mass [kg m^2].
    alpha : float
        Body x coordinate of the braked-wheel axle [m] (negative: behind the CoM).
    b : float
        Half track [m]; Brake 1 (left) at y_r = +b, Brake 2 (right) at y_r = -b.
    mu_k, mu_s : float
        Kinetic and static friction coefficients of a braked wheel (both wheels).
    g : float
        Gravity [m/s^2].
    F_max : float
        Drive-force saturation [N].
    F_deadzone : float
        Commands with smaller magnitude give no force [N].
    substep : float
        Largest integration substep [s].
    v_noload : float
        No-load speed of the drive: the force available in the direction of motion falls
        linearly from F_max at rest to zero at this wheel speed [m/s]; 0: no limit.
    tau_motor : float
        Time constant of the first-order lag of the drive force [s]; 0: instant.
    brake_delay_on, brake_delay_off : float
        Delay from a brake command to the brake gripping, and to it letting go [s].
    mu_k_1, mu_s_1, mu_k_2, mu_s_2 : float
        Kinetic and static friction of the Brake 1 (left) and Brake 2 (right) wheel;
        -1: use mu_k, mu_s.
    c_roll : float
        Rolling resistance of a wheel whose brake is off: force c_roll N against its rolling.
    fault : str
        An actuator fault (one of :data:`FAULTS`): ``brake_1_off``/``brake_2_off`` (the
        brake ignores its command), ``brake_1_on``/``brake_2_on`` (stays engaged),
        ``drive_off`` (no force), ``drive_stuck`` (holds the force of the moment it
        failed); ``none`` for a healthy robot.
    fault_time : float
        When the fault begins, counted from the start of the run [s].
    """

    m: float = 3.0
    I: float = 0.05
    alpha: float = -0.10
    b: float = 0.12
    mu_k: float = 0.7
    mu_s: float = 0.9
    g: float = 9.81
    F_max: float = 15.0
    F_deadzone: float = 1.5
    substep: float = 1e-3
    v_noload: float = 0.0
    tau_motor: float = 0.0
    brake_delay_on: float = 0.0
    brake_delay_off: float = 0.0
    mu_k_1: float = UNSET
    mu_s_1: float = UNSET
    mu_k_2: float = UNSET
    mu_s_2: float = UNSET
    c_roll: float = 0.0
    fault: str = "none"
    fault_time: float = 0.0

    def __post_init__(self):
        if self.fault not in FAULTS:
            raise ParameterError(f"parameter fault must be one of {', '.join(FAULTS)} (got {self.fault!r})")
        positive = (lambda v: v > 0, "positive")
        nonneg = (lambda v: v >= 0, "zero or positive")
        rules = {
            "m": positive, "I": positive, "b": positive, "g": positive,
            "F_max": positive, "substep": positive,
            "mu_k": nonneg, "mu_s": nonneg, "F_deadzone": nonneg,
            "alpha": (lambda v: True, "a number"),
            "v_noload": nonneg, "tau_motor": nonneg, "brake_delay_on": nonneg,
            "brake_delay_off": nonneg, "c_roll": nonneg, "fault_time": nonneg,
        }
        for f in fields(self):
            if f.name == "fault":
                continue
            ok, what = rules.get(f.name) or (lambda v: v >= 0 or v == UNSET,
                                             f"zero or positive, or {UNSET:g} to use {f.name[:4]}")
            check_value(f.name, getattr(self, f.name), ok, what)
        for wheel in (1, 2):
            (mu_k, k_name), (mu_s, s_name) = (self._wheel_value(base, wheel) for base in ("mu_k", "mu_s"))
            if mu_s < mu_k:
                which = "" if k_name == "mu_k" and s_name == "mu_s" else f" on the Brake {wheel} wheel"
                raise ParameterError(f"parameter {s_name} must be >= {k_name}{which} "
                                     f"(got {s_name}={mu_s}, {k_name}={mu_k})")
        if self.F_deadzone >= self.F_max:
            raise ParameterError(
                f"parameter F_deadzone must be below F_max (got {self.F_deadzone} >= {self.F_max})")

    def _wheel_value(self, base, wheel):
        own = f"{base}_{wheel}"
        value = getattr(self, own)
        return (getattr(self, base), base) if value == UNSET else (value, own)

    def wheel_friction(self, wheel):
        """(mu_k, mu_s) of the Brake ``wheel`` wheel (1 = left, 2 = right), common values filled in."""
        return self._wheel_value("mu_k", wheel)[0], self._wheel_value("mu_s", wheel)[0]

    @property
    def normal_load(self):
        """Normal force at each of the three contacts, m g / 3 [N]."""
        return self.m * self.g / 3.0

    @property
    def yaw_inertia_axle(self):
        """I + m alpha^2: the inertia of the constrained 2-DOF system [kg m^2]."""
        return self.I + self.m * self.alpha ** 2

    def pivot_inertia(self, y_p):
        """I^(p) = I + m (alpha^2 + y_p^2): inertia about a stuck wheel at y_r = y_p."""
        return self.I + self.m * (self.alpha ** 2 + y_p ** 2)


@dataclass(frozen=True)
class ControllerParams:
    """Gains and thresholds of the sliding mode parking controller.

    Parameters
    ----------
    lambda1, lambda2 : float
        Slopes of the sliding surfaces S = de/dt + lambda e [1/s].
    Kp, Kd : float
        Reaching-phase PD gains on the heading error [N/rad], [N s/rad].
    K1, K2 : float
        Stopping-law gains on the distance to the stop point and its rate [N/m], [N s/m].
    F_slide : float
        Friction compensation added to the stopping law while sliding [N].
    F_min : float
        Lower bound on |F_d| in the reaching and sliding phases (motor dead zone) [N].
    F_max : float
        Largest |F_d| the controller commands [N].
    F_reach_max : float
        Largest |F_d| while pivoting, so that the pivot wheel keeps sticking [N].
    v_max : float
        Cruise speed along a surface [m/s].
    a_halt : float
        Deceleration assumed when both brakes halt the robot [m/s^2].
    lookahead : float
        Line-of-sight distance of the frozen sliding line [m].
    approach_distance : float
        A target closer than this (and off its final line) is approached via a point this far
        from it on the final line [m].
    pivot_error_max : float
        Heading error at which the pivot PD saturates (bounds the pivot rate) [rad].
    alpha, b : float
        Robot geometry the controller assumes [m] (axle position, half track).
    heading_tol : float
        Heading error that ends a reaching phase [rad].
    park_heading_tol : float
        Heading error that parking accepts [rad].
    via_heading_tol : float
        Heading error accepted at an intermediate waypoint, and up to which a leg that starts
        on its final line slides at once without pivoting first [rad].
    rate_tol : float
        Yaw rate below which a reaching phase may end [rad/s].
    position_tol : float
        Distance error that parking accepts [m].
    halt_margin : float
        Distance before the stop point at which the brakes close at the latest [m].
    v_stop : float
        Speed below which the robot counts as stopped [m/s].
    line_tol : float
        Lateral offset from the final line below which S1 is not needed [m].
    hold_time : float
        Time spent parked at an intermediate waypoint [s].
    rate_filter : float
        Time constant of the first-order filter on the estimated rates [s].
    v_guard : float
        Margin over v_max at which the supervisor halts and re-plans [m/s].
    slip_dist : float
        Distance the pivot wheel's ground point may move before the pivot counts as slipping [m].
    slip_factor : float
        Factor on the pivot force cap after each detected slip.
    F_pivot_min : float
        Smallest pivot force cap the slip adaptation goes down to [N].
    adapt_time : float
        Time constant of the adapted friction compensation, K2 / adapt_time its integral gain [s].
    free_band : float
        Band of |S| in which the free-rolling (both brakes off) sliding law keeps the brakes off [rad/s].
    lateral_tol : float
        Lateral offset from the final line that parking accepts [m].
    max_replans : float
        Supervisor halts after which the controller stops and reports ``stop_reason`` 3.
    stop_window : float
        Window of the pose differences that decide "stopped" and "slipping" [s].
    a_ramp : float
        Largest rate of rise of the sliding law's speed reference [m/s^2].
    v_coast : float
        Below this speed of the stopping law the sliding law uses the free-rolling state too,
        and its speed reference stays at this value up to the halt [m/s].
    pivot_shift_max : float
        Largest shift of the final pivot's start point for a lateral offset from S1 [m].
    brake_dwell : float
        Shortest time between two brake switches of the sliding law (solenoid delays) [s].
    pivot_integral_time : float
        Integral time of the pivot PD, acting on the heading error clamped to ``pivot_band``;
        its term is bounded by ``F_min`` [s].
    pivot_band : float
        Heading error up to which the pivot's integral action takes the error as it is [rad].
    v_band : float
        Speed above the reference at which the free-rolling sliding law engages a brake [m/s].
    omega_guard : float
        Yaw rate while pivoting at which the supervisor halts and re-plans [rad/s].
    heading_lost : float
        Heading error on a sliding surface beyond which the supervisor halts and re-plans [rad].
    max_attempts : float
        Halts on S2 that did not park (re-pivot, re-approach, slide again) per waypoint after
        which the controller stops and reports ``stop_reason`` 3.
    slide_integral_time : float
        Integral time of the heading error in the sliding surfaces S1 and S2 [s].
    slide_integral_max : float
        Bound on the integral term of the sliding surfaces, as a heading error [rad].
    """

    lambda1: float = 2.0
    lambda2: float = 2.0
    Kp: float = 16.0
    Kd: float = 8.0
    K1: float = 40.0
    K2: float = 40.0
    F_slide: float = 7.5
    F_min: float = 2.0
    F_max: float = 15.0
    F_reach_max: float = 10.0
    v_max: float = 0.5
    a_halt: float = 4.0
    lookahead: float = 0.5
    approach_distance: float = 0.4
    pivot_error_max: float = 0.5
    alpha: float = -0.10
    b: float = 0.12
    heading_tol: float = math.radians(0.5)
    park_heading_tol: float = math.radians(1.0)
    via_heading_tol: float = math.radians(2.0)
    rate_tol: float = 0.05
    position_tol: float = 0.01
    halt_margin: float = 0.003
    v_stop: float = 0.005
    line_tol: float = 0.01
    hold_time: float = 0.2
    rate_filter: float = 0.04
    v_guard: float = 0.25
    slip_dist: float = 0.01
    slip_factor: float = 0.6
    F_pivot_min: float = 1.6
    adapt_time: float = 0.5
    free_band: float = 0.05
    lateral_tol: float = 0.018
    max_replans: float = 6.0
    stop_window: float = 0.1
    a_ramp: float = 1.0
    brake_dwell: float = 0.03
    v_coast: float = 0.1
    pivot_shift_max: float = 0.05
    pivot_integral_time: float = 0.5
    pivot_band: float = 0.05
    v_band: float = 0.005
    omega_guard: float = 2.5
    heading_lost: float = 1.0
    max_attempts: float = 14.0
    slide_integral_time: float = 1.0
    slide_integral_max: float = 0.2

    def __post_init__(self):
        nonneg = {"F_slide", "halt_margin", "rate_filter", "hold_time", "free_band", "brake_dwell"}
        for f in fields(self):
            if f.name == "alpha":
                check_value(f.name, self.alpha, lambda v: True, "a number")
            elif f.name in nonneg:
                check_value(f.name, getattr(self, f.name), lambda v: v >= 0, "zero or positive")
            else:
                check_value(f.name, getattr(self, f.name), lambda v: v > 0, "positive")
        if self.F_min > self.F_max or self.F_reach_max > self.F_max:
            raise ParameterError("parameters F_min and F_reach_max must not exceed F_max")
