"""Physics and control laws of the MAMR, pure Python on the standard library.

This package is bundled into the FMUs; it must import in a bare interpreter.
"""

from .controller import (
    DEFAULT_TARGET,
    PHASE_DESCRIPTION,
    STOP_REASON_DESCRIPTION,
    STOP_REASONS,
    Phase,
    SmcController,
    format_waypoints,
    parse_waypoints,
    wrap_angle,
)
from .params import ControllerParams, ParameterError, PlantParams
from .plant import Plant, motor_force
from .sensor import MocapSensor, SensorParams
from .settings import controller_from_settings

__all__ = [
    "DEFAULT_TARGET", "MocapSensor", "SensorParams", "controller_from_settings",
    "ControllerParams", "ParameterError", "PHASE_DESCRIPTION", "Phase", "Plant",
    "STOP_REASONS", "STOP_REASON_DESCRIPTION",
    "PlantParams", "SmcController", "format_waypoints", "motor_force",
    "parse_waypoints", "wrap_angle",
]
