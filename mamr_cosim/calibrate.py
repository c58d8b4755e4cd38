"""The calibration's former single module: its public names, now defined in :mod:`mamr_cosim.calibration`.

Kept so that ``from mamr_cosim.calibrate import add_calibrate_parser`` (the command line)
and the names scripts used go on working; new code imports :mod:`mamr_cosim.calibration`.
"""

from . import calibration
from .calibration import *  # noqa: F403  (the package's __all__)

__all__ = list(calibration.__all__)
