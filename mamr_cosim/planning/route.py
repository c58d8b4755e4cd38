"""A manoeuvre among obstacles: the planner's via points put into it before anything moves.

:func:`plan_manoeuvre` is what the command line (``--obstacle``, ``--clearance``), the Python
API (:func:`mamr_cosim.manoeuvre` with ``obstacles=``) and a sweep row with ``[[obstacle]]``
tables do: the fixed obstacles go to :func:`~mamr_cosim.planning.planner.plan_route`, and
its via points become the manoeuvre's intermediate waypoints (as ``--via`` gives them); the
manoeuvre keeps every obstacle, fixed and moving, for the run's clearance watch.  Moving
obstacles are not planned around.
"""

import dataclasses
import math

from ..errors import ConfigError
from ..model.obstacles import Box, Circle, parse_obstacle
from ..model.params import ControllerParams
from .planner import DEFAULT_CLEARANCE, plan_route

__all__ = ["controller_params", "obstacles_of", "plan_manoeuvre"]


def obstacles_of(specs):
    """Obstacles from specs (``circle:X,Y,R[@VX,VY]``, ``box:...``) or objects, named ``o1``, ``o2``...

    Parameters
    ----------
    specs : sequence of str, Circle or Box

    Returns
    -------
    tuple of Circle or Box

    Raises
    ------
    ObstacleError
        One line naming a spec that does not parse (a ``ValueError``).
    """
    out = []
    for i, s in enumerate(specs or ()):
        if isinstance(s, (Circle, Box)):
            out.append(s if s.name else dataclasses.replace(s, name=f"o{i + 1}"))
        else:
            out.append(parse_obstacle(s, name=f"o{i + 1}"))
    return tuple(out)


def controller_params(values=None):
    """:class:`~mamr_cosim.model.params.ControllerParams` with the numeric settings of ``values`` on top.

    Parameters
    ----------
    values : dict, optional
        The controller's parameters of a system (others than the table's are ignored).
    """
    names = {f.name for f in dataclasses.fields(ControllerParams)}
    return ControllerParams(**{k: float(v) for k, v in (values or {}).items()
                               if k in names and isinstance(v, (int, float)) and not isinstance(v, bool)})


def plan_manoeuvre(manoeuvre, obstacles, clearance=DEFAULT_CLEARANCE, controller_parameters=None):
    """The manoeuvre with the planner's via points around the fixed obstacles, and every obstacle.

    Parameters
    ----------
    manoeuvre : Manoeuvre
        Start pose and a single waypoint (the target); via points are the planner's.
    obstacles : sequence of str, Circle or Box
        Specs or obstacles; the fixed ones are planned around.
    clearance : float, optional
        Clearance to keep [m] (default 0.05).
    controller_parameters : dict, optional
        The controller's parameters (its geometry and thresholds decide its manoeuvres).

    Returns
    -------
    tuple
        ``(manoeuvre, plan)``: a :class:`~mamr_cosim.parking.manoeuvre.Manoeuvre` with
        ``via + target`` as waypoints and ``obstacles`` set, and the
        :class:`~mamr_cosim.planning.planner.Plan` (None without obstacles: the manoeuvre as given).

    Raises
    ------
    ConfigError
        Via points given with obstacles; a :class:`~mamr_cosim.planning.planner.PlanningError`
        (a start or target meeting an obstacle, no route), one line.
    """
    obstacles = obstacles_of(obstacles)
    if not obstacles:
        return manoeuvre, None
    if len(manoeuvre.waypoints) > 1:
        raise ConfigError(f"run '{manoeuvre.name}' has via points; with obstacles the planner chooses them "
                          "(give the target only)")
    x0, y0, d0 = manoeuvre.start
    xt, yt, dt, direction = manoeuvre.waypoints[-1]
    fixed = [o for o in obstacles if not o.moving]
    plan = plan_route((x0, y0, math.radians(d0)), (xt, yt, math.radians(dt), direction), fixed,
                      clearance=clearance, params=controller_params(controller_parameters))
    via = tuple((x, y, math.degrees(th), d) for x, y, th, d in plan.via)
    final = (xt, yt, dt, int(plan.waypoints[-1][3]))      # the direction the plan chose for the last leg
    return dataclasses.replace(manoeuvre, waypoints=via + (final,), obstacles=obstacles), plan
