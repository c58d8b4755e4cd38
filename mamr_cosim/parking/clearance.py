"""The executed clearance of a run among obstacles: watched at every step, a collision ends the run.

:class:`ClearanceWatch` reads the plant's true pose (``plant.x``, ``plant.y``,
``plant.theta``; not the measured one) after every step and computes
:func:`~mamr_cosim.model.obstacles.min_clearance` of the robot's footprint against every
obstacle where it is at that time (moving ones move).  A clearance of zero or less is a
collision and ends the run there: ``stopped_by`` is ``"collision"``, or
``"collision_while_at_rest"`` when the robot stood still (``|u|`` and ``|omega|`` of the
plant below :data:`AT_REST`, or already parked): a mover ran into it, which is never the
robot's fault.  On the rig the obstacle bodies Motive streams are watched at their measured
pose (``tracked``: the movers unit's columns ``movers.NAME.x``, ``.y``, ``.theta``), as the
robot's own pose there is the measured one.  :class:`ObstaclePoses` gives
``trajectory.csv`` the moving obstacles' poses (columns ``obstacle.NAME.x``, ``.y``,
``.theta``).
"""

import math

from ..cosim.manipulators import Manipulator
from ..model.obstacles import DEFAULT_FOOTPRINT, min_clearance

__all__ = ["AT_REST", "COLLISION", "COLLISION_AT_REST", "ClearanceWatch", "ObstaclePoses", "obstacle_name"]

#: ``stopped_by`` of a run whose robot's footprint met an obstacle while it moved
COLLISION = "collision"
#: ``stopped_by`` of a run in which a moving obstacle met the robot standing still
COLLISION_AT_REST = "collision_while_at_rest"
#: speed [m/s] and yaw rate [rad/s] below which the robot counts as at rest
AT_REST = 1e-3


def obstacle_name(obstacle, index):
    """The obstacle's name, or ``o<index+1>`` for an unnamed one (its trajectory columns)."""
    return obstacle.name or f"o{index + 1}"


class ClearanceWatch(Manipulator):
    """The smallest clearance of the true footprint from the obstacles over a run; stops it at a collision.

    Parameters
    ----------
    obstacles : sequence of Circle or Box
        The floor's obstacles, fixed or moving (at their pose at the run's time).
    footprint : Footprint, optional
        The robot's outline (default: the body and its three wheels).
    tracked : sequence of TrackedShape, optional
        Obstacles whose pose is read from the run's columns ``movers.NAME.x``, ``.y``,
        ``.theta`` at every row (the rig's obstacle bodies).

    Attributes
    ----------
    min_clearance : float
        Smallest clearance seen so far [m] (``math.inf`` before the first row).
    collision : str or None
        :data:`COLLISION` or :data:`COLLISION_AT_REST` once the footprint met an obstacle.
    collision_time : float or None
        When [s].
    """

    def __init__(self, obstacles, footprint=DEFAULT_FOOTPRINT, tracked=()):
        self.obstacles = tuple(obstacles)
        self.tracked = tuple(tracked)
        self.footprint = footprint
        self.min_clearance = math.inf
        self.collision = None
        self.collision_time = None

    def started(self, execution):
        """Find the plant's pose and twist columns, take the first row.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        cols = execution.columns
        self._i = [cols.index(f"plant.{n}") - 1 for n in ("x", "y", "theta")]
        self._twist = [cols.index(f"plant.{n}") - 1 if f"plant.{n}" in cols else None for n in ("u", "omega")]
        col = "controller.parked"
        self._parked = cols.index(col) - 1 if col in cols else None
        self._tracked = [(s, [cols.index(f"movers.{s.name}.{n}") - 1 for n in ("x", "y", "theta")])
                         for s in self.tracked]
        self.min_clearance = math.inf
        self.collision = None
        self.collision_time = None
        self._check(execution)

    def stepped(self, execution):
        """:data:`COLLISION` (or :data:`COLLISION_AT_REST`) when the footprint meets an obstacle.

        Parameters
        ----------
        execution : Execution
            The running execution.

        Returns
        -------
        str or None
        """
        return self._check(execution)

    def at_rest(self, values):
        """Whether the plant stands still (or the controller has parked it) in this row of outputs."""
        if self._parked is not None and values[self._parked]:
            return True
        if any(i is None for i in self._twist):
            return False
        return all(abs(values[i]) < AT_REST for i in self._twist)

    def _check(self, execution):
        v = execution.values
        x, y, th = (v[i] for i in self._i)
        c = min_clearance((x, y, th), self.obstacles, self.footprint, execution.time)
        if self._tracked:
            seen = [s.obstacle(*(v[i] for i in idx)) for s, idx in self._tracked]
            c = min(c, min_clearance((x, y, th), seen, self.footprint))
        self.min_clearance = min(self.min_clearance, c)
        if c <= 0.0 and self.collision is None:
            self.collision = COLLISION_AT_REST if self.at_rest(v) else COLLISION
            self.collision_time = execution.time
            return self.collision
        return None

    def summary(self):
        """``min_clearance`` [m] and ``collision`` (bool) for the run's summary."""
        return {"min_clearance": self.min_clearance if math.isfinite(self.min_clearance) else None,
                "collision": self.collision is not None}


class ObstaclePoses:
    """The moving obstacles' poses as extra columns of ``trajectory.csv``.

    Parameters
    ----------
    obstacles : sequence of Circle or Box
        The obstacles; only the moving ones get columns.
    """

    def __init__(self, obstacles):
        self.moving = [(obstacle_name(o, i), o) for i, o in enumerate(obstacles) if o.moving]
        self.columns = [f"obstacle.{n}.{k}" for n, _ in self.moving for k in ("x", "y", "theta")]

    def values(self, t):
        """The poses at ``t`` [s], laid out as :attr:`columns`."""
        return [v for _, o in self.moving for v in o.pose(t)]
