"""A system: named units, their parameters, a connection table, and how to step them.

The parking loop has two units (``controller`` and ``plant``); a third (a motion-capture
sensor between them, a disturbance, a second robot) is one more entry in ``units`` and a
few rows of ``connections``, never a new code path.  A unit is given by what builds it:
an ``.fmu`` path, ``"model"`` for the in-process model code of that role, a serial port
or pyserial URL (or ``replay:LOG``) for the plant, or a ready :class:`~mamr_cosim.cosim.units.Unit`.
"""

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from .cosim.units import ModelControllerUnit, ModelPlantUnit, ModelSensorUnit, Unit
from .errors import ConfigError
from .fmu.build import DEFAULT_OUT, ROLES

CONNECTIONS = (
    "plant.x -> controller.x",
    "plant.y -> controller.y",
    "plant.theta -> controller.theta",
    "controller.F_d -> plant.F_d",
    "controller.brake_1 -> plant.brake_1",
    "controller.brake_2 -> plant.brake_2",
)
ORDER = ("controller", "plant")
STOP_WHEN = "controller.parked"
#: the loop with a motion-capture sensor between the plant's pose and the controller
SENSED_CONNECTIONS = (
    "plant.x -> sensor.x_true", "plant.y -> sensor.y_true", "plant.theta -> sensor.theta_true",
    "sensor.x -> controller.x", "sensor.y -> controller.y", "sensor.theta -> controller.theta",
    "controller.F_d -> plant.F_d", "controller.brake_1 -> plant.brake_1",
    "controller.brake_2 -> plant.brake_2",
)
#: the sensor samples the pose at t_k, the controller reacts, the plant moves
SENSED_ORDER = ("sensor", "controller", "plant")

#: role -> the in-process model unit that ``"model"`` stands for
MODEL_UNITS = {"plant": ModelPlantUnit, "controller": ModelControllerUnit, "sensor": ModelSensorUnit}


def default_units(fmu_dir=DEFAULT_OUT):
    """The paper's loop from the FMUs in ``fmu_dir``: ``{"controller": ..., "plant": ...}``.

    Parameters
    ----------
    fmu_dir : str or Path, optional
        Folder of the built FMUs (default ``build/fmus``).

    Returns
    -------
    dict of str to Path
    """
    return {role: Path(fmu_dir) / f"{ROLES[role]}.fmu" for role in ORDER}


@dataclass(init=False)
class SystemDescription:
    """The closed loop: named units, their parameters, the connections, the stepping.

    Parameters
    ----------
    units : dict, optional
        Unit name -> what builds it (see :func:`make_unit`); default the controller and
        plant FMUs in ``build/fmus``.
    parameters : dict, optional
        Unit name -> {parameter: value}, set in every run on top of the run's own
        (start pose on the plant, waypoints on the controller).
    connections : sequence of str, optional
        ``"unit.output -> unit.input"`` couplings (default: pose to the controller,
        drive force and brakes to the plant).
    order : sequence of str, optional
        Stepping order (default: controller, then plant, then any other unit as given).
    step : float, optional
        Communication step h [s].
    coupling : str, optional
        ``"gauss-seidel"`` or ``"jacobi"``.
    stop_time : float, optional
        Time limit of a run [s].
    stop_when : str, optional
        Recorded Boolean output that ends a run when true (default ``controller.parked``).
    plant, controller : str, Path or Unit, optional
        Shortcuts for ``units["plant"]`` and ``units["controller"]``.
    plant_parameters, controller_parameters : dict, optional
        Shortcuts for ``parameters["plant"]`` and ``parameters["controller"]``.
    """

    units: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    connections: tuple = CONNECTIONS
    order: tuple = ()
    step: float = 0.01
    coupling: str = "gauss-seidel"
    stop_time: float = 60.0
    stop_when: str = STOP_WHEN

    def __init__(self, units=None, parameters=None, connections=CONNECTIONS, order=None, step=0.01,
                 coupling="gauss-seidel", stop_time=60.0, stop_when=STOP_WHEN, *, plant=None,
                 controller=None, plant_parameters=None, controller_parameters=None):
        self.units = dict(default_units() if units is None else units)
        for role, spec in (("controller", controller), ("plant", plant)):
            if spec is not None:
                self.units[role] = spec
        self.parameters = {n: dict(p) for n, p in (parameters or {}).items()}
        for role, values in (("plant", plant_parameters), ("controller", controller_parameters)):
            if values:
                self.parameters[role] = {**self.parameters.get(role, {}), **values}
        unknown = set(self.parameters) - set(self.units)
        if unknown:
            raise ConfigError(f"parameters given for unknown unit {', '.join(sorted(unknown))} "
                              f"(units: {', '.join(self.units)})")
        self.connections = tuple(connections)
        if order:
            self.order = tuple(order)
        else:
            self.order = tuple(n for n in ORDER if n in self.units) + tuple(
                n for n in self.units if n not in ORDER)
        self.step = step
        self.coupling = coupling
        self.stop_time = stop_time
        self.stop_when = stop_when

    # the two units every parking loop has
    @property
    def plant(self):
        """What builds the plant unit."""
        return self.units.get("plant")

    @property
    def controller(self):
        """What builds the controller unit."""
        return self.units.get("controller")

    @property
    def plant_parameters(self):
        """Parameters set on the plant in every run."""
        return self.parameters.get("plant", {})

    @property
    def controller_parameters(self):
        """Parameters set on the controller in every run."""
        return self.parameters.get("controller", {})

    def replace(self, **changes):
        """A copy with some fields replaced (the shortcuts ``plant=`` ... are accepted too).

        Parameters
        ----------
        **changes
            Field name -> new value.

        Returns
        -------
        SystemDescription
        """
        base = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        unknown = set(changes) - set(base) - {"plant", "controller", "plant_parameters",
                                               "controller_parameters"}
        if unknown:
            raise ConfigError(f"a system has no field named {', '.join(sorted(unknown))}")
        for k in ("plant_parameters", "controller_parameters"):
            if k in changes:
                role = k.split("_")[0]
                params = dict(base["parameters"])
                params[role] = dict(changes.pop(k) or {})
                base["parameters"] = params
        if "units" in changes and "order" not in changes:
            base["order"] = None
        base.update(changes)
        return SystemDescription(**base)

    def to_json(self):
        """A JSON-able dict (unit objects are named by their kind).

        Returns
        -------
        dict
            Every field; a unit given as an object becomes its class name.
        """
        # not asdict: it would deep-copy unit objects (one holding a lock cannot be copied)
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["parameters"] = {n: dict(p) for n, p in self.parameters.items()}
        d["units"] = {n: str(v) if isinstance(v, (str, Path)) else type(v).__name__
                      for n, v in self.units.items()}
        d["connections"] = list(self.connections)
        d["order"] = list(self.order)
        return d

    @classmethod
    def from_json(cls, data):
        """Inverse of :meth:`to_json` (units must be paths, URLs or ``"model"``).

        Parameters
        ----------
        data : dict
            Field name -> value, as :meth:`to_json` writes it; missing fields take
            their defaults.

        Returns
        -------
        SystemDescription

        Raises
        ------
        ConfigError
            When ``data`` has a key that is not a field.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"system description has unknown keys: {', '.join(sorted(unknown))}")
        return cls(**data)

    def build_units(self):
        """One unit object per entry of :attr:`units`, by name (see :func:`make_unit`).

        Returns
        -------
        dict of str to Unit
        """
        return {name: make_unit(name, spec) for name, spec in self.units.items()}


def with_sensor(system, sensor, parameters=None):
    """``system`` with a motion-capture sensor between the plant's pose and the controller.

    Parameters
    ----------
    system : SystemDescription
        A loop with the standard connections (plant pose to the controller).
    sensor : str, Path or Unit
        What builds the sensor: ``MocapSensor.fmu``, ``"model"`` or a unit object.
    parameters : dict, optional
        Sensor parameters (frame rate, latency, noise, drops, seed).

    Returns
    -------
    SystemDescription
    """
    if tuple(system.connections) != CONNECTIONS:
        raise ConfigError("a sensor can be added to the standard loop only; give the connections yourself")
    units = {**system.units, "sensor": sensor}
    params = {**system.parameters, "sensor": {**system.parameters.get("sensor", {}), **(parameters or {})}}
    return system.replace(units=units, parameters=params, connections=SENSED_CONNECTIONS, order=SENSED_ORDER)


def make_unit(name, spec):
    """Build the unit ``name`` of a system from its ``spec``.

    Parameters
    ----------
    name : str
        The unit's name in the system (``"plant"``, ``"controller"``, ``"sensor"``, ...).
    spec : str, Path or Unit
        An ``.fmu`` path; ``"model"`` for the in-process model of that role; a unit object
        (returned as it is); for the plant, a serial port or pyserial URL (the robot, see
        :mod:`mamr_cosim.hil`) or ``replay:LOG``.

    Returns
    -------
    Unit

    Raises
    ------
    ConfigError
        When the spec names nothing this tool can build for that unit.
    """
    if isinstance(spec, Unit):
        return spec
    text = str(spec)
    if text == "model":
        if name not in MODEL_UNITS:
            raise ConfigError(f"{name}: no in-process model for a unit named '{name}' "
                              f"(there are: {', '.join(MODEL_UNITS)})")
        return MODEL_UNITS[name](name)
    if text.endswith(".fmu"):
        from .cosim.fmi import FmuUnit
        return FmuUnit(text, name)
    if name == "plant":
        from .hil import ReplayPlantUnit, SerialPlantUnit
        if text.startswith("replay:"):
            return ReplayPlantUnit(text[len("replay:"):], name)
        return SerialPlantUnit(text, name)
    raise ConfigError(f"{name}: '{text}' is neither an .fmu file nor 'model'")
