"""The one parser from a unit spec to a unit.

A unit spec says what fills a role of the parking system:

- a :class:`~mamr_cosim.cosim.units.Unit` object, used as it is;
- ``"model"``: the in-process model of that role (:mod:`mamr_cosim.parking.model_units`);
- a path ending in ``.fmu``: that FMU (:class:`~mamr_cosim.cosim.fmi.FmuUnit`);
- for the controller, ``schedule:FILE``: a command schedule CSV (``time,F_d,brake_1,brake_2``,
  e.g. from ``mamr-cosim optimal``) played open loop;
- for the plant, ``replay:LOG`` (a logged robot run played back), ``pil`` (the firmware in
  simavr with the rig emulator around it, started by the unit itself) or anything else: a
  serial port or pyserial URL of the robot.

:func:`unit_kind` names the kind of a spec (also of the class names a run folder's
``system.json`` records for unit objects); :func:`make_unit` builds it.  Every module that
needs to know what a spec stands for (the command line, calibration, the NatNet pose source)
asks these two.  The robot's units live in :mod:`mamr_cosim.hil`, a layer above this one:
they are named here as plug-ins (``module:class``) and imported when a spec needs them.
"""

import importlib

from ..cosim.units import Unit
from ..errors import ConfigError
from .model_units import ModelControllerUnit, ModelPlantUnit, ModelSensorUnit
from .roles import CONTROLLER, PLANT, SENSOR

__all__ = ["KINDS", "MODEL_UNITS", "ROBOT_UNITS", "is_robot", "make_unit", "unit_kind"]

#: role -> the in-process model unit that ``"model"`` stands for
MODEL_UNITS = {PLANT: ModelPlantUnit, CONTROLLER: ModelControllerUnit, SENSOR: ModelSensorUnit}
#: the kinds of unit spec
KINDS = ("unit", "model", "fmu", "schedule", "replay", "pil", "serial")
#: the plant kinds that are the robot or its log, as plug-ins of the HIL layer
ROBOT_UNITS = {"serial": "mamr_cosim.hil.adapter:SerialPlantUnit",
               "replay": "mamr_cosim.hil.replay:ReplayPlantUnit",
               "pil": "mamr_cosim.hil.pil_unit:PilPlantUnit"}
#: class names ``SystemDescription.to_json`` records for unit objects, by kind
_RECORDED = {"ModelPlantUnit": "model", "ModelControllerUnit": "model", "ModelSensorUnit": "model",
             "FmuUnit": "fmu", "SerialPlantUnit": "serial", "ReplayPlantUnit": "replay",
             "PilPlantUnit": "pil", "ScheduleControllerUnit": "schedule"}
REPLAY_PREFIX = "replay:"
SCHEDULE_PREFIX = "schedule:"


def unit_kind(spec):
    """What a unit spec stands for: one of :data:`KINDS`.

    Parameters
    ----------
    spec : str, Path or Unit
        A unit object, ``"model"``, an ``.fmu`` path, ``replay:LOG``, ``pil``, a serial port or
        URL, or the class name a run folder records for a unit object.

    Returns
    -------
    str
        ``"unit"``, ``"model"``, ``"fmu"``, ``"schedule"``, ``"replay"``, ``"pil"`` or ``"serial"``
        (any other text).
    """
    if isinstance(spec, Unit):
        return "unit"
    text = str(spec)
    if text == "model":
        return "model"
    if text.endswith(".fmu"):
        return "fmu"
    if text.startswith(REPLAY_PREFIX):
        return "replay"
    if text.startswith(SCHEDULE_PREFIX):
        return "schedule"
    if text == "pil":
        return "pil"
    return _RECORDED.get(text, "serial")


def is_robot(spec):
    """True when ``spec`` is the robot itself (a serial port or the PIL rig), not a model or a log.

    Parameters
    ----------
    spec : str, Path or Unit

    Returns
    -------
    bool
    """
    return unit_kind(spec) in ("serial", "pil")


def _robot_unit(kind):
    module, _, name = ROBOT_UNITS[kind].partition(":")
    return getattr(importlib.import_module(module), name)


def make_unit(name, spec):
    """Build the unit ``name`` of a system from its ``spec``.

    Parameters
    ----------
    name : str
        The unit's name in the system (``"plant"``, ``"controller"``, ``"sensor"``, ...).
    spec : str, Path or Unit
        See :func:`unit_kind`.

    Returns
    -------
    Unit

    Raises
    ------
    ConfigError
        When the spec names nothing this tool can build for that unit.
    """
    kind = unit_kind(spec)
    if kind == "unit":
        return spec
    text = str(spec)
    if kind == "model":
        if name not in MODEL_UNITS:
            raise ConfigError(f"{name}: no in-process model for a unit named '{name}' "
                              f"(there are: {', '.join(MODEL_UNITS)})")
        return MODEL_UNITS[name](name)
    if kind == "fmu":
        from ..cosim.fmi import FmuUnit
        return FmuUnit(text, name)
    if kind == "schedule":
        if name != CONTROLLER:
            raise ConfigError(f"{name}: a command schedule ('{text}') plays in the controller slot only")
        from .schedule_unit import ScheduleControllerUnit, load_schedule_file
        return ScheduleControllerUnit(load_schedule_file(text[len(SCHEDULE_PREFIX):]), name)
    if name != PLANT:
        raise ConfigError(f"{name}: '{text}' is neither an .fmu file nor 'model'")
    if kind == "pil":
        return _robot_unit("pil")(name)
    if kind == "replay":
        return _robot_unit("replay")(text[len(REPLAY_PREFIX):], name)
    return _robot_unit("serial")(text, name)
