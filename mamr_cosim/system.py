"""Compatibility: the system description lives in :mod:`mamr_cosim.parking.system`."""

from .parking.system import (  # noqa: F401
    CONNECTIONS,
    MODEL_UNITS,
    ORDER,
    SENSED_CONNECTIONS,
    SENSED_ORDER,
    STOP_WHEN,
    SystemDescription,
    default_units,
    make_unit,
    with_sensor,
)
