"""Every parameter of the MAMR model, declared once: the plant, the controller, the fault
monitor's thresholds, the motion-capture sensor, and the pose and target a manoeuvre sets.

Each field is declared with its default (docs/physics.md), unit, description, bounds and whether
it is tunable (:func:`~mamr_cosim.model.parameter.param`); the FMU variable tables
(:mod:`mamr_cosim.model.interface`), the parameter-file and ``--set`` checks, the docs'
parameter tables and the studies' parameter names are made from these declarations.
"""

import enum
import math

from .parameter import (
    ANY,
    NON_NEGATIVE,
    POSITIVE,
    Bounds,
    Parameter,
    ParameterError,
    ParameterTable,
    check_fields,
    check_value,
    param,
    parameter_set,
    table_of,
)

__all__ = [
    "CONTROLLER", "FAULTS", "FAULT_DESCRIPTION", "FRICTION_PAIRS", "MONITOR", "PLANT", "POSE", "SENSOR",
    "MOVERS", "OBSTACLES", "TARGET", "UNSET", "WAYPOINTS", "ControllerParams", "Fault", "MonitorParams",
    "ParameterError", "PlantParams", "SensorParams", "check_value", "table_of",
]

# a per-wheel friction coefficient with this value takes the common mu_k or mu_s
UNSET = -1.0

#: the actuator faults the plant can have (parameter ``fault``); a fault's Integer code
#: (the fault monitor's ``fault`` output) is its index here: see :class:`Fault`
FAULTS = ("none", "brake_1_off", "brake_2_off", "brake_1_on", "brake_2_on", "drive_off", "drive_stuck")

#: the Integer enumeration of :data:`FAULTS`: NONE = 0, BRAKE_1_OFF = 1, BRAKE_2_OFF = 2,
#: BRAKE_1_ON = 3, BRAKE_2_ON = 4, DRIVE_OFF = 5, DRIVE_STUCK = 6
Fault = enum.IntEnum("Fault", [(name.upper(), code) for code, name in enumerate(FAULTS)])
Fault.__doc__ = "Actuator fault codes: the index of the fault's name in FAULTS."

#: one line naming each code, for an FMU variable's description
FAULT_DESCRIPTION = "; ".join(f"{f.value}={FAULTS[f.value]}" for f in Fault)


def _per_wheel(common):
    return Bounds(0.0, special=UNSET, allowed=f"zero or positive, or {UNSET:g} to use {common}")


@parameter_set("Physical parameters of the robot.")
class PlantParams:
    m: float = param(3.0, "kg", "total mass", POSITIVE)
    I: float = param(0.05, "kg.m2", "yaw inertia about the centre of mass", POSITIVE)
    alpha: float = param(-0.10, "m", "body x of the braked-wheel axle (negative: behind the CoM)", ANY)
    b: float = param(0.12, "m", "half track; Brake 1 (left) at y_r=+b, Brake 2 (right) at y_r=-b",
                     POSITIVE)
    mu_k: float = param(0.7, "", "kinetic friction coefficient of a braked wheel (both, unless mu_k_1, "
                        "mu_k_2 set)", NON_NEGATIVE, tunable=True)
    mu_s: float = param(0.9, "", "static friction coefficient of a braked wheel (>= mu_k; both, unless "
                        "mu_s_1, mu_s_2 set)", NON_NEGATIVE, tunable=True)
    g: float = param(9.81, "m/s2", "gravity", POSITIVE)
    F_max: float = param(15.0, "N", "drive force saturation", POSITIVE, tunable=True)
    F_deadzone: float = param(1.5, "N", "drive commands of smaller magnitude give no force", NON_NEGATIVE,
                              tunable=True)
    substep: float = param(1e-3, "s", "largest integration substep", POSITIVE)
    v_noload: float = param(0.0, "m/s", "drive no-load speed: force available along the motion falls "
                            "linearly to 0 at this speed; 0: no limit", NON_NEGATIVE)
    tau_motor: float = param(0.0, "s", "time constant of the first-order lag of the drive force; 0: instant",
                             NON_NEGATIVE)
    brake_delay_on: float = param(0.0, "s", "delay from a brake-on command to the brake gripping",
                                  NON_NEGATIVE)
    brake_delay_off: float = param(0.0, "s", "delay from a brake-off command to the brake letting go",
                                   NON_NEGATIVE)
    mu_k_1: float = param(UNSET, "", "kinetic friction of the Brake 1 (left) wheel; -1: use mu_k",
                          _per_wheel("mu_k"), tunable=True)
    mu_s_1: float = param(UNSET, "", "static friction of the Brake 1 (left) wheel; -1: use mu_s",
                          _per_wheel("mu_s"), tunable=True)
    mu_k_2: float = param(UNSET, "", "kinetic friction of the Brake 2 (right) wheel; -1: use mu_k",
                          _per_wheel("mu_k"), tunable=True)
    mu_s_2: float = param(UNSET, "", "static friction of the Brake 2 (right) wheel; -1: use mu_s",
                          _per_wheel("mu_s"), tunable=True)
    c_roll: float = param(0.0, "", "rolling resistance of a wheel whose brake is off "
                          "(force c_roll m g / 3)", NON_NEGATIVE, tunable=True)
    fault: str = param("none", "", "actuator fault: none, brake_1_off, brake_2_off, brake_1_on, brake_2_on, "
                       "drive_off, drive_stuck (the force of the moment it failed)", choices=FAULTS)
    fault_time: float = param(0.0, "s", "when the fault begins, from the start of the run", NON_NEGATIVE)

    def __post_init__(self):
        check_fields(self)
        for wheel in (1, 2):
            (mu_k, own_k), (mu_s, own_s) = self._wheel(wheel)
            if mu_s < mu_k:
                k_name, s_name = own_k or PLANT.mu_k.name, own_s or PLANT.mu_s.name
                which = "" if not (own_k or own_s) else f" on the Brake {wheel} wheel"
                raise ParameterError(f"parameter {s_name} must be >= {k_name}{which} "
                                     f"(got {s_name}={mu_s}, {k_name}={mu_k})")
        if self.F_deadzone >= self.F_max:
            raise ParameterError(
                f"parameter F_deadzone must be below F_max (got {self.F_deadzone} >= {self.F_max})")

    def _wheel(self, wheel):
        """((mu_k, name), (mu_s, name)) of a wheel: its own value and name when set, else the common one."""
        own_k, own_s = (PLANT.mu_k_1, PLANT.mu_s_1) if wheel == 1 else (PLANT.mu_k_2, PLANT.mu_s_2)
        k, s = getattr(self, own_k.name), getattr(self, own_s.name)
        return ((self.mu_k, None) if k == UNSET else (k, own_k.name),
                (self.mu_s, None) if s == UNSET else (s, own_s.name))

    def wheel_friction(self, wheel):
        """(mu_k, mu_s) of the Brake ``wheel`` wheel (1 = left, 2 = right), common values filled in.

        Parameters
        ----------
        wheel : int
            1 (left) or 2 (right).
        """
        (mu_k, _), (mu_s, _) = self._wheel(wheel)
        return mu_k, mu_s

    @property
    def normal_load(self):
        """Normal force at each of the three contacts, m g / 3 [N]."""
        return self.m * self.g / 3.0

    @property
    def yaw_inertia_axle(self):
        """I + m alpha^2: the inertia of the constrained 2-DOF system [kg m^2]."""
        return self.I + self.m * self.alpha ** 2

    def pivot_inertia(self, y_p):
        """I^(p) = I + m (alpha^2 + y_p^2): inertia about a stuck wheel at y_r = y_p.

        Parameters
        ----------
        y_p : float
            Body y of the stuck wheel [m].
        """
        return self.I + self.m * (self.alpha ** 2 + y_p ** 2)


PLANT = table_of(PlantParams)


def _gain(default, unit, description, bounds=POSITIVE):
    # every controller gain and threshold may change between steps (a branched run)
    return param(default, unit, description, bounds, tunable=True)


class ControllerFields:
    """The base of :class:`ControllerParams`: empty here; in the compiled build its fields are C
    slots (``params.pxd``) the control laws read directly."""


@parameter_set("Gains and thresholds of the sliding mode parking controller.")
class ControllerParams(ControllerFields):
    lambda1: float = _gain(2.0, "1/s", "slope of the sliding surface S1 = de/dt + lambda1 e")
    lambda2: float = _gain(2.0, "1/s", "slope of the sliding surface S2 = de/dt + lambda2 e")
    Kp: float = _gain(16.0, "N/rad", "reaching-phase proportional gain on the heading error")
    Kd: float = _gain(8.0, "N.s/rad", "reaching-phase derivative gain on the heading error")
    K1: float = _gain(40.0, "N/m", "stopping-law gain on the distance to the stop point")
    K2: float = _gain(40.0, "N.s/m", "stopping-law gain on the rate of that distance")
    F_slide: float = _gain(7.5, "N", "friction compensation added to the stopping law while sliding",
                           NON_NEGATIVE)
    F_min: float = _gain(2.0, "N", "lower bound on |F_d| in the reaching and sliding phases "
                         "(motor dead zone)")
    F_max: float = _gain(15.0, "N", "largest |F_d| the controller commands")
    F_reach_max: float = _gain(10.0, "N", "largest |F_d| while pivoting, so that the pivot wheel keeps "
                               "sticking")
    v_max: float = _gain(0.5, "m/s", "cruise speed along a surface")
    a_halt: float = _gain(4.0, "m/s2", "deceleration assumed when both brakes halt the robot")
    lookahead: float = _gain(0.5, "m", "line-of-sight distance of the frozen sliding line")
    approach_distance: float = _gain(0.4, "m", "a target closer than this (and off its final line) is "
                                     "approached via a point this far from it on the final line")
    pivot_error_max: float = _gain(0.5, "rad", "heading error at which the pivot PD saturates (bounds the "
                                   "pivot rate)")
    alpha: float = _gain(-0.10, "m", "body x of the braked-wheel axle the controller assumes", ANY)
    b: float = _gain(0.12, "m", "half track the controller assumes")
    heading_tol: float = _gain(math.radians(0.5), "rad", "heading error that ends a reaching phase")
    park_heading_tol: float = _gain(math.radians(1.0), "rad", "heading error that parking accepts")
    via_heading_tol: float = _gain(math.radians(2.0), "rad", "heading error accepted at an intermediate "
                                   "waypoint, and up to which a leg that starts on its final line slides at "
                                   "once without pivoting first")
    rate_tol: float = _gain(0.05, "rad/s", "yaw rate below which a reaching phase may end")
    position_tol: float = _gain(0.01, "m", "distance error that parking accepts")
    halt_margin: float = _gain(0.003, "m", "distance before the stop point at which the brakes close at the "
                               "latest", NON_NEGATIVE)
    v_stop: float = _gain(0.005, "m/s", "speed below which the robot counts as stopped")
    line_tol: float = _gain(0.01, "m", "lateral offset from the final line below which S1 is not "
                            "needed")
    hold_time: float = _gain(0.2, "s", "time spent parked at an intermediate waypoint", NON_NEGATIVE)
    rate_filter: float = _gain(0.04, "s", "time constant of the first-order filter on the estimated rates",
                               NON_NEGATIVE)
    v_guard: float = _gain(0.25, "m/s", "margin over v_max at which the supervisor halts and re-plans")
    slip_dist: float = _gain(0.01, "m", "distance the pivot wheel's ground point may move before the pivot "
                             "counts as slipping")
    slip_geometry_tol: float = _gain(0.045, "m", "error of the assumed wheel position (alpha, b) the slip "
                                     "test allows: a pivot slips only when no ground point within this of "
                                     "the assumed wheel stayed within slip_dist of where it was (3 cm in "
                                     "each of alpha and b is 4.2 cm)", NON_NEGATIVE)
    slip_factor: float = _gain(0.6, "", "factor on the pivot force cap after each detected slip")
    F_pivot_min: float = _gain(1.6, "N", "smallest pivot force cap the slip adaptation goes down to")
    adapt_time: float = _gain(0.5, "s", "time constant of the adapted friction compensation, K2 / adapt_time "
                              "its integral gain")
    free_band: float = _gain(0.05, "rad/s", "band of |S| in which the free-rolling (both brakes off) sliding "
                             "law keeps the brakes off", NON_NEGATIVE)
    lateral_tol: float = _gain(0.018, "m", "lateral offset from the final line that parking accepts")
    max_replans: float = _gain(6.0, "", "supervisor halts after which the controller stops and reports "
                               "stop_reason 3")
    stop_window: float = _gain(0.1, "s", "window of the pose differences that decide \"stopped\" and "
                               "\"slipping\"")
    a_ramp: float = _gain(1.0, "m/s2", "largest rate of rise of the sliding law's speed reference")
    brake_dwell: float = _gain(0.03, "s", "shortest time between two brake switches of the sliding law "
                               "(solenoid delays)", NON_NEGATIVE)
    v_coast: float = _gain(0.1, "m/s", "below this speed of the stopping law the sliding law uses the "
                           "free-rolling state too, and its speed reference stays at this value up to "
                           "the halt")
    pivot_shift_max: float = _gain(0.05, "m", "largest shift of the final pivot's start point for a lateral "
                                   "offset from S1")
    pivot_integral_time: float = _gain(0.5, "s", "integral time of the pivot PD, acting on the heading error "
                                       "clamped to pivot_band; its term is bounded by F_min")
    pivot_band: float = _gain(0.05, "rad", "heading error up to which the pivot's integral action takes the "
                              "error as it is")
    v_band: float = _gain(0.005, "m/s", "speed above the reference at which the free-rolling sliding law "
                          "engages a brake")
    omega_guard: float = _gain(2.5, "rad/s", "yaw rate while pivoting at which the supervisor halts and "
                               "re-plans")
    heading_lost: float = _gain(1.0, "rad", "heading error on a sliding surface beyond which the supervisor "
                                "halts and re-plans")
    max_attempts: float = _gain(14.0, "", "halts on S2 that did not park (re-pivot, re-approach, slide "
                                "again) per waypoint after which the controller stops and reports "
                                "stop_reason 3")
    slide_integral_time: float = _gain(1.0, "s", "integral time of the heading error in the sliding surfaces "
                                       "S1 and S2")
    slide_integral_max: float = _gain(0.2, "rad", "bound on the integral term of the sliding surfaces, as a "
                                      "heading error")

    def __post_init__(self):
        check_fields(self)
        if self.F_min > self.F_max or self.F_reach_max > self.F_max:
            raise ParameterError("parameters F_min and F_reach_max must not exceed F_max")


CONTROLLER = table_of(ControllerParams)


@parameter_set("Parameters of the motion-capture sensor.")
class SensorParams:
    frame_rate: float = param(120.0, "Hz", "frames per second; frame k is taken at t = k / frame_rate",
                              POSITIVE)
    latency: float = param(0.0, "s", "age of the pose a frame shows when it is taken", NON_NEGATIVE)
    noise_xy: float = param(0.0, "m", "standard deviation of the position noise, each axis", NON_NEGATIVE)
    noise_theta: float = param(0.0, "rad", "standard deviation of the heading noise", NON_NEGATIVE)
    drop_probability: float = param(0.0, "", "probability that a frame is lost (the previous value is kept)",
                                    Bounds(0.0, 1.0, high_open=True))
    seed: int = param(0, "", "seed of the noise and drop sequence")
    body_x: float = param(0.0, "m", "body x of the point whose pose the rigid body reports (its pivot "
                          "point), from the centre of mass", ANY)
    body_y: float = param(0.0, "m", "body y of that point, from the centre of mass", ANY)

    def __post_init__(self):
        check_fields(self)


SENSOR = table_of(SensorParams)

#: the plant FMU's start pose (a manoeuvre's, not the robot's: not in a parameter file)
POSE = ParameterTable((
    Parameter("x0", 0.0, "m", "initial x"),
    Parameter("y0", 0.0, "m", "initial y"),
    Parameter("theta0", 0.0, "rad", "initial heading"),
))
#: the controller FMU's target (a manoeuvre's: not in a parameter file); the defaults are
#: :data:`~mamr_cosim.model.controller.DEFAULT_TARGET`
TARGET = ParameterTable((
    Parameter("x_f", 2.0, "m", "target x"),
    Parameter("y_f", 0.0, "m", "target y"),
    Parameter("theta_f", 0.0, "rad", "target heading"),
))
#: the controller FMU's waypoint string (overrides the target when set)
WAYPOINTS = Parameter("waypoints", "", "", "targets 'x,y,deg[,fwd|back];...' in metres and degrees; "
                      "overrides x_f, y_f, theta_f when set", type="String")
#: the controller FMU's moving obstacles, which its supervisor yields to (model/yielding.py)
OBSTACLES = Parameter("obstacles", "", "", "moving obstacles 'circle:X,Y,R@VX,VY;box:X,Y,W,H,DEG@VX,VY' "
                      "(metres, degrees, m/s) the supervisor stops and waits for; fixed ones are "
                      "ignored (the via points are planned around them)", type="String")
#: the controller FMU's tracked movers: their shapes; their poses and velocities are inputs (model/movers.py)
MOVERS = Parameter("movers", "", "", "tracked moving obstacles 'NAME:circle:R;NAME:box:W,H' (metres) whose "
                   "pose and velocity are the inputs mover1_x ... mover4_vy, in this order", type="String")


def _threshold(default, unit, description, bounds=POSITIVE):
    return param(default, unit, description, bounds)


class MonitorFields:
    """The base of :class:`MonitorParams`: empty here; in the compiled build its fields are C slots
    (``params.pxd``) the fault monitor's rules read directly."""


@parameter_set("Thresholds of the fault monitor (docs/faults.md argues each value).")
class MonitorParams(MonitorFields):
    alpha: float = _threshold(-0.10, "m", "body x of the braked-wheel axle the controller assumes", ANY)
    b: float = _threshold(0.12, "m", "half track the controller assumes")
    F_deadzone: float = _threshold(1.5, "N", "drive dead zone the controller assumes", NON_NEGATIVE)
    F_margin: float = _threshold(0.5, "N", "a drive command counts as driving when |F_d| >= F_deadzone + "
                                 "F_margin", NON_NEGATIVE)
    window: float = _threshold(0.2, "s", "length of the least-squares window of the velocity estimate")
    accel_span: float = _threshold(0.2, "s", "time between the two velocity estimates whose difference is "
                                   "the acceleration")
    settle: float = _threshold(0.08, "s", "time a command pattern must have been held before the velocity "
                               "windows may count: brake delay + motor lag + mocap latency", NON_NEGATIVE)
    persist: float = _threshold(0.15, "s", "time the evidence of a brake or drive-stuck rule must hold "
                                "without a break")
    stall_persist: float = _threshold(0.15, "s", "time the robot must stay at rest under a drive command "
                                      "before a stall counts")
    resolve_time: float = _threshold(1.0, "s", "an ambiguous stall (drive off, or the other brake stuck on) "
                                     "not resolved by other evidence within this time is concluded as "
                                     "drive_off; inf: never",
                                     Bounds(0.0, low_open=True, special=math.inf, allowed="positive or inf"))
    v_move: float = _threshold(0.03, "m/s", "speed above which the robot (a wheel) moves")
    v_rest: float = _threshold(0.012, "m/s", "speed below which the robot counts as at rest (u and b omega)")
    pivot_ratio: float = _threshold(0.08, "", "a wheel is at rest in a pivot when its speed is below v_rest "
                                    "+ pivot_ratio times the other wheel's")
    yaw_min: float = _threshold(0.2, "rad/s", "yaw rate below which the robot does not turn (rolls straight, "
                                "with straight_ratio)")
    yaw_gain_min: float = _threshold(0.15, "rad/s", "change of that yaw rate over accel_span below which the "
                                     "brake gives no torque")
    a_stuck: float = _threshold(0.2, "m/s2", "acceleration along a motion with no drive command (or against "
                                "the command) above which the drive is stuck")
    straight_ratio: float = _threshold(0.25, "", "the robot rolls straight when |b omega| < straight_ratio "
                                       "|u| (and |omega| < yaw_min)")
    a_brake: float = _threshold(0.3, "m/s2", "deceleration against a drive command above which both wheels "
                                "brake")
    a_roll: float = _threshold(0.15, "m/s2", "acceleration along the drive above which a straight roll under "
                               "one commanded brake means no brake grips (F_d >= 2 N on a 6 kg robot gives "
                               ">= 0.28 m/s^2)")
    a_brake_idle: float = _threshold(0.5, "m/s2", "with no drive and one brake commanded, a straight "
                                     "deceleration above this means both wheels brake (one sliding brake "
                                     "alone would yaw the robot)")
    m_max: float = _threshold(6.0, "kg", "heaviest robot the monitor allows for")
    c_roll_max: float = _threshold(0.02, "", "largest rolling resistance of a free wheel it allows for",
                                   NON_NEGATIVE)
    F_max: float = _threshold(15.0, "N", "the drive's force limit, as the plant's")
    v_noload: float = _threshold(0.0, "m/s", "the drive's no-load speed, as the plant's (0: no speed "
                                 "limit)", NON_NEGATIVE)
    g: float = _threshold(9.81, "m/s2", "gravity")
    spin_max: float = _threshold(3.0, "rad/s", "above this yaw rate the robot spins (a runaway, where the "
                                 "gyroscopic coupling moves the instantaneous centre of rotation anywhere): "
                                 "no brake is judged")
    pivot_spin_max: float = _threshold(2.0, "rad/s", "pivots about the wheel whose brake is commanded off "
                                       "count only below this yaw rate: a slippery robot sliding backward on "
                                       "one brake yaws up toward 3 rad/s, and its free wheel then passes "
                                       "through rest for a while")
    F_against: float = _threshold(3.0, "N", "smallest |F_d| against the motion for the drive-off test while "
                                  "moving")
    a_against: float = _threshold(0.08, "m/s2", "a drive force against the motion that decelerates it by "
                                  "less than this is not acting")
    v_cruise: float = _threshold(0.1, "m/s", "speed above which a steady slide under the drive is a cruise: "
                                 "the force that holds it balances the friction")
    a_steady: float = _threshold(0.15, "m/s2", "a cruise's acceleration stays below this")
    cruise_age: float = _threshold(1.0, "s", "how long a cruise's force stays the reference of the "
                                   "lost-drive rule")
    F_rise: float = _threshold(2.0, "N", "the lost-drive rule needs the mean drive force over the last "
                               "accel_span this much above the cruise's")
    a_lost: float = _threshold(0.5, "m/s2", "deceleration along that raised drive force above which the "
                               "force does not reach the ground (drive_off); at least what both brakes "
                               "gripping, each with the friction the cruise force balanced, would give the "
                               "lightest robot")
    m_min: float = _threshold(2.0, "kg", "lightest robot the monitor allows for")
    lost_persist: float = _threshold(0.08, "s", "time the lost-drive evidence must hold")
    hold_rest: float = _threshold(1.2, "s", "a pose repeated exactly is a sensor holding its last frame (a "
                                  "stream that paused or stopped), not evidence, until it has been held this "
                                  "long; then it is a robot at rest (a noise-free sensor). Longer than the "
                                  "pose source's own timeout (a HIL link's link_timeout, up to 1 s), so that "
                                  "a stopped stream ends the run as a lost link before it can look like a "
                                  "stalled drive")

    def __post_init__(self):
        check_fields(self)


MONITOR = table_of(MonitorParams)

#: (kinetic, static) friction coefficients of the plant, paired: common, Brake 1, Brake 2
FRICTION_PAIRS = ((PLANT.mu_k, PLANT.mu_s), (PLANT.mu_k_1, PLANT.mu_s_1), (PLANT.mu_k_2, PLANT.mu_s_2))
