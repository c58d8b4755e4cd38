"""One manoeuvre: where the robot starts and the waypoints it parks through.

:class:`Manoeuvre` is the one description of a parking run's task, whoever asks for it: a
named scenario, the command line's ``--start/--target/--via``, the Python API's
:func:`mamr_cosim.manoeuvre`, a row of a sweep.  The robot and its non-idealities are the
system's (parameters of its units), not the manoeuvre's.
"""

import math
from dataclasses import dataclass

from ..errors import ConfigError

__all__ = ["DIRECTIONS", "Manoeuvre", "ScenarioRun", "custom_run", "parse_pose", "parse_waypoint"]

#: the direction word of a waypoint -> the controller's direction (+1 forward, -1 backward)
DIRECTIONS = {"fwd": 1, "back": -1}
_DIRECTION_WORDS = {0: "", 1: ",fwd", -1: ",back"}


@dataclass(frozen=True)
class Manoeuvre:
    """One manoeuvre: start pose and waypoints (metres, degrees; direction +1, -1 or 0 = auto).

    Parameters
    ----------
    name : str
        Name of the run (its output folder).
    start : tuple
        Start pose ``(x, y, deg)``.
    waypoints : tuple
        ``(x, y, deg, direction)`` per waypoint; the last one is where the robot parks.
    obstacles : tuple, optional
        The floor's obstacles (:class:`~mamr_cosim.model.obstacles.Circle`, ``Box``, fixed or
        moving): a run with obstacles watches the true pose's clearance from them
        (:mod:`mamr_cosim.parking.clearance`); the via points around the fixed ones are the
        planner's (:func:`mamr_cosim.planning.route.plan_manoeuvre`), already in ``waypoints``.
    """

    name: str
    start: tuple
    waypoints: tuple
    obstacles: tuple = ()

    @classmethod
    def of(cls, start, *waypoints, name="custom"):
        """A manoeuvre from a start pose through waypoints, checked and as floats.

        Parameters
        ----------
        start : sequence of float
            Start pose ``(x, y, deg)`` in metres and degrees.
        *waypoints : sequence
            ``(x, y, deg)`` or ``(x, y, deg, direction)`` with direction +1 (forward),
            -1 (backward) or 0 (the controller chooses).
        name : str, optional
            Name of the run.

        Returns
        -------
        Manoeuvre

        Raises
        ------
        ConfigError
            For a start pose or waypoint of the wrong shape, or no waypoint.
        """
        if len(start) != 3:
            raise ConfigError(f"start pose must be (x, y, deg), got {start!r}")
        if not waypoints:
            raise ConfigError("a manoeuvre needs at least one waypoint")
        points = []
        for w in waypoints:
            if len(w) not in (3, 4) or (len(w) == 4 and w[3] not in (-1, 0, 1)):
                raise ConfigError(f"waypoint must be (x, y, deg[, direction +1/-1/0]), got {w!r}")
            points.append(tuple(float(v) for v in w[:3]) + (int(w[3]) if len(w) == 4 else 0,))
        return cls(str(name), tuple(float(v) for v in start), tuple(points))

    @property
    def target(self):
        """The final waypoint (x, y, deg)."""
        return self.waypoints[-1][:3]

    def waypoint_string(self):
        """The controller's ``waypoints`` parameter for this manoeuvre."""
        return ";".join(f"{x:.17g},{y:.17g},{d:.17g}{_DIRECTION_WORDS[w[3] if len(w) > 3 else 0]}"
                        for w in self.waypoints for x, y, d in [w[:3]])

    def to_json(self):
        """``{"name", "start", "waypoints"}`` as a run folder's ``system.json`` records it.

        With obstacles, also ``"obstacles"``: their specs
        (:func:`~mamr_cosim.model.obstacles.format_obstacle`); a mover on a path is in
        ``"obstacle_paths"`` instead: ``{"name", "shape", "path"}`` (its rows ``t, x, y, theta``).

        Returns
        -------
        dict
        """
        out = {"name": self.name, "start": self.start, "waypoints": self.waypoints}
        if self.obstacles:
            from ..model.obstacles import format_obstacle
            from .movers import shape_of

            specs = [format_obstacle(o) for o in self.obstacles if not o.path]
            if specs:
                out["obstacles"] = specs
            shapes = [(shape_of(o, i), o.path) for i, o in enumerate(self.obstacles) if o.path]
            if shapes:
                out["obstacle_paths"] = [{"name": s.name, "shape": s.spec().split(":", 1)[1],
                                          "path": [list(r) for r in path]} for s, path in shapes]
        return out


#: the name the manoeuvre had before it was the one description (kept for importers)
ScenarioRun = Manoeuvre


def parse_pose(text, option="pose"):
    """Parse ``"x,y,deg"`` (metres, degrees) into a tuple of floats."""
    parts = str(text).replace(" ", "").split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{option} '{text}' must be x,y,deg (metres, metres, degrees), e.g. 0,1,30")
    return values


def parse_waypoint(text, option="waypoint"):
    """Parse ``"x,y,deg[,fwd|back]"`` into ``(x, y, deg, direction)`` (0: the controller chooses)."""
    parts = str(text).replace(" ", "").split(",")
    direction = 0
    if len(parts) == 4 and parts[3] in DIRECTIONS:
        direction = DIRECTIONS[parts.pop()]
    elif len(parts) == 4:
        raise ConfigError(f"{option} '{text}': the fourth entry must be {' or '.join(DIRECTIONS)} "
                          f"(got '{parts[3]}')")
    try:
        return parse_pose(",".join(parts), option) + (direction,)
    except ConfigError:
        raise ConfigError(f"{option} '{text}' must be x,y,deg[,fwd|back] (metres, metres, degrees), "
                          "e.g. 2,0,0,fwd") from None


def custom_run(base, start=None, target=None, via=()):
    """A manoeuvre from ``base`` with the start, target or via points replaced."""
    start = parse_pose(start, "--start") if start is not None else base.start
    final = parse_waypoint(target, "--target") if target is not None else base.waypoints[-1]
    middle = tuple(parse_waypoint(v, "--via") for v in via) if via else base.waypoints[:-1]
    return Manoeuvre("custom", start, middle + (final,), base.obstacles)
