"""A system: named units, their parameters, a connection table, and how to step them.

The parking loop has two units (``controller`` and ``plant``); a third (a motion-capture
sensor between them, a disturbance, a second robot) is one more entry in ``units`` and a
few rows of ``connections``, never a new code path.  A unit is given by what builds it:
an ``.fmu`` path, ``"model"`` for the in-process model code of that role, a serial port
or pyserial URL (or ``replay:LOG``) for the plant, or a ready
:class:`~mamr_cosim.cosim.units.Unit` (the one parser: :mod:`mamr_cosim.parking.unit_spec`).
"""

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from ..defaults import COUPLING, STEP, STOP_TIME
from ..errors import ConfigError
from ..fmu.build import fmu_dir_or_default
from .roles import CONNECTIONS, ORDER, ROLES, SENSED_CONNECTIONS, SENSED_ORDER, STOP_WHEN
from .unit_spec import MODEL_UNITS, make_unit

__all__ = ["CONNECTIONS", "MODEL_UNITS", "ORDER", "SENSED_CONNECTIONS", "SENSED_ORDER", "STOP_WHEN",
           "SystemDescription", "default_units", "make_unit", "with_sensor"]


def default_units(fmu_dir=None):
    """The paper's loop from the FMUs in ``fmu_dir``: ``{"controller": ..., "plant": ...}``.

    Parameters
    ----------
    fmu_dir : str or Path, optional
        Folder of the built FMUs (default :func:`~mamr_cosim.fmu.build.default_fmu_dir`, the
        per-user cache).

    Returns
    -------
    dict of str to Path
    """
    fmu_dir = fmu_dir_or_default(fmu_dir)
    return {role: fmu_dir / f"{ROLES[role]}.fmu" for role in ORDER}


@dataclass(init=False)
class SystemDescription:
    """The closed loop: named units, their parameters, the connections, the stepping.

    Parameters
    ----------
    units : dict, optional
        Unit name -> what builds it (see :func:`make_unit`); default the controller and
        plant FMUs in the per-user cache (:func:`default_units`).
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
    step: float = STEP
    coupling: str = COUPLING
    stop_time: float = STOP_TIME
    stop_when: str = STOP_WHEN

    def __init__(self, units=None, parameters=None, connections=CONNECTIONS, order=None, step=STEP,
                 coupling=COUPLING, stop_time=STOP_TIME, stop_when=STOP_WHEN, *, plant=None,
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
