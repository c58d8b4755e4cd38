"""Compatibility: manoeuvres live in :mod:`mamr_cosim.parking.manoeuvre`, the paper's scenarios in
:mod:`mamr_cosim.parking.scenarios`."""

from .parking.manoeuvre import DIRECTIONS, Manoeuvre, ScenarioRun, custom_run, parse_pose, parse_waypoint  # noqa: F401
from .parking.scenarios import DEFAULT_SCENARIO, SCENARIOS, Scenario, get_scenario  # noqa: F401
