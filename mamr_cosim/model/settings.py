"""The controller as its FMU parameters describe it: gains by name and the strings of the
waypoints, the moving obstacles and the tracked movers (shared by the FMU and the in-process unit)."""

from .controller import SmcController
from .movers import parse_movers
from .params import ControllerParams
from .waypoints import DEFAULT_TARGET, parse_waypoints
from .yielding import parse_obstacles


def controller_from_settings(gains, waypoints="", target=DEFAULT_TARGET, obstacles="", movers=""):
    """The controller as the FMU parameters describe it (shared by the FMU and the in-process unit).

    Parameters
    ----------
    gains : dict
        Fields of :class:`ControllerParams` by name.
    waypoints : str
        A waypoint string (:func:`parse_waypoints`); when not blank it replaces ``target``.
    target : tuple
        ``(x_f, y_f, theta_f)`` in metres and radians.
    obstacles : str, optional
        The moving obstacles to yield to (:func:`~.yielding.parse_obstacles`).
    movers : str, optional
        The tracked movers' shapes (:func:`~.movers.parse_movers`); their poses are inputs.
    """
    text = str(waypoints or "")
    points = parse_waypoints(text) if text.strip() else [tuple(float(v) for v in target) + (0,)]
    return SmcController(ControllerParams(**{k: float(v) for k, v in gains.items()}), points,
                         movers=parse_obstacles(obstacles), tracked=parse_movers(movers))
