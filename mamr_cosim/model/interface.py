"""The variables of each unit, one table each: what the FMU wrappers declare, the
in-process units offer and the serial adapter answers with.

The parameters are those declared in :mod:`mamr_cosim.model.params` (name, unit,
description, tunable), in their declaration order.

Each entry is a :class:`Declared`; outputs also name how the value is read off the
model object (``read``), so the slave's ``_publish``, the in-process unit's
``get_outputs`` and the adapter share one list.
"""

from dataclasses import dataclass

from .controller import NO_FAULT_TIME, PHASE_DESCRIPTION, STOP_REASON_DESCRIPTION
from .movers import MAX_MOVERS, mover_inputs
from .params import CONTROLLER, FAULT_DESCRIPTION, MOVERS, OBSTACLES, PLANT, POSE, SENSOR, TARGET, WAYPOINTS
from .phases import REPORTED


@dataclass(frozen=True)
class Declared:
    """A variable of an FMU this package builds, as the model's table declares it.

    The FMU wrappers (``fmu_src``) register these with pythonfmu, and the parking layer
    turns them into the co-simulation core's :class:`mamr_cosim.cosim.units.Variable`
    (:func:`mamr_cosim.parking.model_units.unit_variables`): the core knows no table of
    this robot, and the model (bundled into the FMUs alone) imports nothing above it.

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


def parameter_variables(table):
    """The FMU parameters of a :class:`~mamr_cosim.model.parameter.ParameterTable` (or of Parameters).

    Parameters
    ----------
    table : iterable of Parameter
        The declarations (:mod:`mamr_cosim.model.params`).
    """
    return tuple(Declared(p.name, p.type, "parameter", p.unit, p.description, p.tunable) for p in table)


# ------------------------------------------------------------------ plant
PLANT_PARAMETERS = parameter_variables(PLANT + POSE)
PLANT_INPUTS = (
    Declared("F_d", "Real", "input", "N", "drive force command along x_r"),
    Declared("brake_1", "Boolean", "input", "", "Brake 1 (left wheel) on"),
    Declared("brake_2", "Boolean", "input", "", "Brake 2 (right wheel) on"),
)
PLANT_OUTPUTS = (
    Declared("x", "Real", "output", "m", "x of the centre of mass, global frame"),
    Declared("y", "Real", "output", "m", "y of the centre of mass, global frame"),
    Declared("theta", "Real", "output", "rad", "heading from the global x axis, counter-clockwise"),
    Declared("u", "Real", "output", "m/s", "forward speed of the centre of mass along x_r"),
    Declared("omega", "Real", "output", "rad/s", "yaw rate"),
    Declared("wheel_speed_1", "Real", "output", "m/s",
             "speed of the left (Brake 1) wheel contact along x_r"),
    Declared("wheel_speed_2", "Real", "output", "m/s",
             "speed of the right (Brake 2) wheel contact along x_r"),
)
PLANT_OUTPUT_NAMES = tuple(v.name for v in PLANT_OUTPUTS)


def read_plant(plant):
    """The plant's outputs in the order of :data:`PLANT_OUTPUTS`."""
    w1, w2 = plant.wheel_speeds
    return [plant.x, plant.y, plant.theta, plant.u, plant.omega, w1, w2]


# ------------------------------------------------------------------ controller
CONTROLLER_TARGET = parameter_variables(TARGET)
DEFAULT_TARGET_VALUES = TARGET.defaults()
CONTROLLER_PARAMETERS = parameter_variables((*TARGET, WAYPOINTS, OBSTACLES, MOVERS, *CONTROLLER))
CONTROLLER_INPUTS = (
    Declared("x", "Real", "input", "m", "measured x"),
    Declared("y", "Real", "input", "m", "measured y"),
    Declared("theta", "Real", "input", "rad", "measured heading"),
)
_MOVER_UNITS = {"x": ("m", "x"), "y": ("m", "y"), "theta": ("rad", "heading"), "vx": ("m/s", "x velocity"),
                "vy": ("m/s", "y velocity")}
#: the tracked movers' poses and velocity estimates (the ``movers`` parameter names their shapes)
MOVER_INPUTS = tuple(
    Declared(name, "Real", "input", _MOVER_UNITS[name.split("_", 1)[1]][0],
             f"tracked mover {k}: measured {_MOVER_UNITS[name.split('_', 1)[1]][1]}")
    for k in range(1, MAX_MOVERS + 1) for name in mover_inputs(k))
CONTROLLER_INPUTS = CONTROLLER_INPUTS + MOVER_INPUTS
CONTROLLER_OUTPUTS = (
    Declared("F_d", "Real", "output", "N", "drive force command along x_r"),
    Declared("brake_1", "Boolean", "output", "", "Brake 1 (left wheel) on"),
    Declared("brake_2", "Boolean", "output", "", "Brake 2 (right wheel) on"),
    Declared("phase", "Integer", "output", "", "controller phase: " + PHASE_DESCRIPTION),
    Declared("S", "Real", "output", "rad/s", "value of the active sliding surface de/dt + lambda e"),
    Declared("theta_d", "Real", "output", "rad", "desired heading of the active sliding surface"),
    Declared("waypoint", "Integer", "output", "", "index of the active waypoint, from 0"),
    Declared("parked", "Boolean", "output", "", "true once the last waypoint is reached"),
    Declared("stop_reason", "Integer", "output", "",
             "why the controller stopped the robot: " + STOP_REASON_DESCRIPTION),
    Declared("fault", "Integer", "output", "",
             "actuator fault the controller concluded from the pose: " + FAULT_DESCRIPTION),
    Declared("fault_time", "Real", "output", "s",
             f"when the fault was concluded; {NO_FAULT_TIME:g} while none"),
)


def read_controller(c):
    """The controller's outputs in the order of :data:`CONTROLLER_OUTPUTS` (Booleans as 0/1, as in FMI).

    Read from its command and mode parts (the values of its output properties, without a
    property call per output at every step).
    """
    cmd, mode = c.cmd, c.mode
    phase = mode.phase
    return [cmd.F_d, int(cmd.brake_left), int(cmd.brake_right), int(REPORTED.get(phase, phase)), cmd.S,
            cmd.theta_d, int(mode.waypoint), int(mode.parked), int(mode.stop_reason), int(mode.fault),
            mode.fault_time]


# ------------------------------------------------------------------ motion-capture sensor
SENSOR_PARAMETERS = parameter_variables(SENSOR)
SENSOR_INPUTS = (
    Declared("x_true", "Real", "input", "m", "true x of the centre of mass (from the plant)"),
    Declared("y_true", "Real", "input", "m", "true y of the centre of mass (from the plant)"),
    Declared("theta_true", "Real", "input", "rad", "true heading (from the plant)"),
)
SENSOR_OUTPUTS = (
    Declared("x", "Real", "output", "m", "measured x, held between frames"),
    Declared("y", "Real", "output", "m", "measured y, held between frames"),
    Declared("theta", "Real", "output", "rad", "measured heading, held between frames"),
    Declared("frame_age", "Real", "output", "s",
             "age of the pose the held value shows (time since its frame plus latency)"),
    Declared("frames_dropped", "Integer", "output", "", "frames lost so far"),
)


def read_sensor(sensor, t):
    """The sensor's outputs at time ``t`` in the order of :data:`SENSOR_OUTPUTS`."""
    return [sensor.x, sensor.y, sensor.theta, sensor.frame_age(t), int(sensor.frames_dropped)]
