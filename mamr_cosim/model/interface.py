"""The variables of each unit, one table each: what the FMU wrappers declare, the
in-process units offer and the serial adapter answers with.

Each entry is a :class:`Variable`; outputs also name how the value is read off the
model object (``read``), so the slave's ``_publish``, the in-process unit's
``get_outputs`` and the adapter share one list.
"""

from dataclasses import dataclass, fields

from .controller import DEFAULT_TARGET, NO_FAULT_TIME, PHASE_DESCRIPTION, STOP_REASON_DESCRIPTION
from .params import FAULT_DESCRIPTION, ControllerParams, PlantParams
from .sensor import SensorParams


@dataclass(frozen=True)
class Variable:
    """A unit's variable as the master sees it.

    Parameters
    ----------
    name : str
        Variable name, as in the FMU's model description.
    type : str
        ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"String"``.
    causality : str
        ``"input"``, ``"output"`` or ``"parameter"``.
    unit : str, optional
        Unit of a Real (``"m"``, ``"rad"``, ...).
    description : str, optional
        One line of what it is.
    tunable : bool, optional
        A parameter that may change between steps.
    """

    name: str
    type: str
    causality: str
    unit: str = ""
    description: str = ""
    tunable: bool = False


def _param(name, unit, text, tunable=False, type_="Real"):
    return Variable(name, type_, "parameter", unit, text, tunable)


# ------------------------------------------------------------------ plant
_PLANT_PARAMETER_TEXT = {
    "m": ("kg", "total mass"),
    "I": ("kg.m2", "yaw inertia about the centre of mass"),
    "alpha": ("m", "body x of the braked-wheel axle (negative: behind the CoM)"),
    "b": ("m", "half track; Brake 1 (left) at y_r=+b, Brake 2 (right) at y_r=-b"),
    "mu_k": ("", "kinetic friction coefficient of a braked wheel (both, unless mu_k_1, mu_k_2 set)"),
    "mu_s": ("", "static friction coefficient of a braked wheel (>= mu_k; both, unless mu_s_1, mu_s_2 set)"),
    "g": ("m/s2", "gravity"),
    "F_max": ("N", "drive force saturation"),
    "F_deadzone": ("N", "drive commands of smaller magnitude give no force"),
    "substep": ("s", "largest integration substep"),
    "v_noload": ("m/s", "drive no-load speed: force available along the motion falls linearly "
                        "to 0 at this speed; 0: no limit"),
    "tau_motor": ("s", "time constant of the first-order lag of the drive force; 0: instant"),
    "brake_delay_on": ("s", "delay from a brake-on command to the brake gripping"),
    "brake_delay_off": ("s", "delay from a brake-off command to the brake letting go"),
    "mu_k_1": ("", "kinetic friction of the Brake 1 (left) wheel; -1: use mu_k"),
    "mu_s_1": ("", "static friction of the Brake 1 (left) wheel; -1: use mu_s"),
    "mu_k_2": ("", "kinetic friction of the Brake 2 (right) wheel; -1: use mu_k"),
    "mu_s_2": ("", "static friction of the Brake 2 (right) wheel; -1: use mu_s"),
    "c_roll": ("", "rolling resistance of a wheel whose brake is off (force c_roll m g / 3)"),
    "fault": ("", "actuator fault: none, brake_1_off, brake_2_off, brake_1_on, brake_2_on, drive_off, "
                  "drive_stuck (the force of the moment it failed)"),
    "fault_time": ("s", "when the fault begins, from the start of the run"),
}
# may change between steps (floor and drive conditions), e.g. in a branched run
PLANT_TUNABLE = ("mu_k", "mu_s", "mu_k_1", "mu_s_1", "mu_k_2", "mu_s_2", "c_roll", "F_max", "F_deadzone")
PLANT_PARAMETERS = tuple(
    _param(f.name, *_PLANT_PARAMETER_TEXT[f.name], tunable=f.name in PLANT_TUNABLE,
           type_="String" if f.type in (str, "str") else "Real")
    for f in fields(PlantParams)
) + (_param("x0", "m", "initial x"), _param("y0", "m", "initial y"),
     _param("theta0", "rad", "initial heading"))
PLANT_INPUTS = (
    Variable("F_d", "Real", "input", "N", "drive force command along x_r"),
    Variable("brake_1", "Boolean", "input", "", "Brake 1 (left wheel) on"),
    Variable("brake_2", "Boolean", "input", "", "Brake 2 (right wheel) on"),
)
PLANT_OUTPUTS = (
    Variable("x", "Real", "output", "m", "x of the centre of mass, global frame"),
    Variable("y", "Real", "output", "m", "y of the centre of mass, global frame"),
    Variable("theta", "Real", "output", "rad", "heading from the global x axis, counter-clockwise"),
    Variable("u", "Real", "output", "m/s", "forward speed of the centre of mass along x_r"),
    Variable("omega", "Real", "output", "rad/s", "yaw rate"),
    Variable("wheel_speed_1", "Real", "output", "m/s",
             "speed of the left (Brake 1) wheel contact along x_r"),
    Variable("wheel_speed_2", "Real", "output", "m/s",
             "speed of the right (Brake 2) wheel contact along x_r"),
)
PLANT_OUTPUT_NAMES = tuple(v.name for v in PLANT_OUTPUTS)


def read_plant(plant):
    """The plant's outputs in the order of :data:`PLANT_OUTPUTS`."""
    w1, w2 = plant.wheel_speeds
    return [plant.x, plant.y, plant.theta, plant.u, plant.omega, w1, w2]


# ------------------------------------------------------------------ controller
_GAIN_UNITS = {
    "lambda1": "1/s", "lambda2": "1/s", "Kp": "N/rad", "Kd": "N.s/rad", "K1": "N/m",
    "K2": "N.s/m", "F_slide": "N", "F_min": "N", "F_max": "N", "F_reach_max": "N",
    "v_max": "m/s", "a_halt": "m/s2", "lookahead": "m", "approach_distance": "m",
    "pivot_error_max": "rad", "alpha": "m", "b": "m",
    "heading_tol": "rad", "park_heading_tol": "rad", "via_heading_tol": "rad", "rate_tol": "rad/s",
    "position_tol": "m",
    "halt_margin": "m", "v_stop": "m/s", "line_tol": "m", "hold_time": "s", "rate_filter": "s",
    "v_guard": "m/s", "slip_dist": "m", "slip_factor": "", "F_pivot_min": "N", "adapt_time": "s",
    "free_band": "rad/s", "lateral_tol": "m", "max_replans": "", "stop_window": "s",
    "a_ramp": "m/s2", "brake_dwell": "s", "v_coast": "m/s", "pivot_shift_max": "m",
    "pivot_integral_time": "s", "pivot_band": "rad", "v_band": "m/s", "omega_guard": "rad/s",
    "heading_lost": "rad", "max_attempts": "", "slide_integral_time": "s", "slide_integral_max": "rad",
}


def _gain_descriptions():
    """First line of each parameter's entry in the ControllerParams docstring."""
    lines = (ControllerParams.__doc__ or "").splitlines()
    out = {}
    for i, line in enumerate(lines):
        names = [n.strip() for n in line.split(":")[0].split(",")]
        if ":" in line and all(n in _GAIN_UNITS for n in names) and i + 1 < len(lines):
            for n in names:
                out[n] = lines[i + 1].strip()
    return out


_GAIN_TEXT = _gain_descriptions()
CONTROLLER_TARGET = (
    _param("x_f", "m", "target x"), _param("y_f", "m", "target y"),
    _param("theta_f", "rad", "target heading"),
)
DEFAULT_TARGET_VALUES = dict(zip(("x_f", "y_f", "theta_f"), DEFAULT_TARGET, strict=True))
CONTROLLER_PARAMETERS = CONTROLLER_TARGET + (
    _param("waypoints", "", "targets 'x,y,deg[,fwd|back];...' in metres and degrees; "
           "overrides x_f, y_f, theta_f when set", type_="String"),
) + tuple(
    # gains may change between steps (tunable), e.g. in a branched run
    _param(f.name, _GAIN_UNITS.get(f.name, ""), _GAIN_TEXT.get(f.name, f.name), tunable=True)
    for f in fields(ControllerParams)
)
CONTROLLER_INPUTS = (
    Variable("x", "Real", "input", "m", "measured x"),
    Variable("y", "Real", "input", "m", "measured y"),
    Variable("theta", "Real", "input", "rad", "measured heading"),
)
CONTROLLER_OUTPUTS = (
    Variable("F_d", "Real", "output", "N", "drive force command along x_r"),
    Variable("brake_1", "Boolean", "output", "", "Brake 1 (left wheel) on"),
    Variable("brake_2", "Boolean", "output", "", "Brake 2 (right wheel) on"),
    Variable("phase", "Integer", "output", "", "controller phase: " + PHASE_DESCRIPTION),
    Variable("S", "Real", "output", "rad/s", "value of the active sliding surface de/dt + lambda e"),
    Variable("theta_d", "Real", "output", "rad", "desired heading of the active sliding surface"),
    Variable("waypoint", "Integer", "output", "", "index of the active waypoint, from 0"),
    Variable("parked", "Boolean", "output", "", "true once the last waypoint is reached"),
    Variable("stop_reason", "Integer", "output", "",
             "why the controller stopped the robot: " + STOP_REASON_DESCRIPTION),
    Variable("fault", "Integer", "output", "",
             "actuator fault the controller concluded from the pose: " + FAULT_DESCRIPTION),
    Variable("fault_time", "Real", "output", "s",
             f"when the fault was concluded; {NO_FAULT_TIME:g} while none"),
)


def read_controller(c):
    """The controller's outputs in the order of :data:`CONTROLLER_OUTPUTS` (Booleans as 0/1, as in FMI)."""
    return [c.F_d, int(c.brake_left), int(c.brake_right), int(c.phase), c.S, c.theta_d,
            int(c.waypoint), int(c.parked), int(c.stop_reason), int(c.fault), c.fault_time]


# ------------------------------------------------------------------ motion-capture sensor
_SENSOR_PARAMETER_TEXT = {
    "frame_rate": ("Hz", "frames per second; frame k is taken at t = k / frame_rate"),
    "latency": ("s", "age of the pose a frame shows when it is taken"),
    "noise_xy": ("m", "standard deviation of the position noise, each axis"),
    "noise_theta": ("rad", "standard deviation of the heading noise"),
    "drop_probability": ("", "probability that a frame is lost (the previous value is kept)"),
    "seed": ("", "seed of the noise and drop sequence"),
}
SENSOR_PARAMETERS = tuple(
    _param(f.name, *_SENSOR_PARAMETER_TEXT[f.name], type_="Integer" if f.name == "seed" else "Real")
    for f in fields(SensorParams))
SENSOR_INPUTS = (
    Variable("x_true", "Real", "input", "m", "true x of the centre of mass (from the plant)"),
    Variable("y_true", "Real", "input", "m", "true y of the centre of mass (from the plant)"),
    Variable("theta_true", "Real", "input", "rad", "true heading (from the plant)"),
)
SENSOR_OUTPUTS = (
    Variable("x", "Real", "output", "m", "measured x, held between frames"),
    Variable("y", "Real", "output", "m", "measured y, held between frames"),
    Variable("theta", "Real", "output", "rad", "measured heading, held between frames"),
    Variable("frame_age", "Real", "output", "s",
             "age of the pose the held value shows (time since its frame plus latency)"),
    Variable("frames_dropped", "Integer", "output", "", "frames lost so far"),
)


def read_sensor(sensor, t):
    """The sensor's outputs at time ``t`` in the order of :data:`SENSOR_OUTPUTS`."""
    return [sensor.x, sensor.y, sensor.theta, sensor.frame_age(t), int(sensor.frames_dropped)]


def variables(*groups):
    """Name -> :class:`Variable` over several of the tables above."""
    return {v.name: v for group in groups for v in group}
