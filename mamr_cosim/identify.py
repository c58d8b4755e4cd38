"""Compatibility: the command schedule unit lives in :mod:`mamr_cosim.parking.schedule_unit`;
``mamr-cosim identify`` is :mod:`mamr_cosim.cli.identify`."""

from .parking.schedule_unit import (  # noqa: F401
    SCHEDULE_DONE,
    ScheduleControllerUnit,
    get_schedule,
    is_schedule,
    load_schedule_file,
)
