"""The tracked movers of a run: a unit that gives the controller their poses and velocities.

A mover the controller is not told the future of (one following a CSV path in simulation,
a rigid body Motive streams on the rig) is seen as the rig sees it: :class:`MoversUnit`
outputs each one's current pose and a velocity estimate (``movers.NAME.x``, ``.y``,
``.theta``, ``.vx``, ``.vy``), wired to the controller's inputs ``mover<k>_*``
(:mod:`mamr_cosim.model.movers`), the shapes going to its ``movers`` parameter
(:func:`with_movers`).  What it samples is a source: :class:`PathSource` (the true
path, the velocity by finite differences of successive samples) or the NatNet pose
source's obstacle bodies (:meth:`mamr_cosim.hil.natnet_pose.NatNetPose.obstacle_source`).
"""

from ..cosim.units import Unit, Variable
from ..errors import ConfigError
from ..model.interface import MOVER_INPUTS
from ..model.movers import INPUT_FIELDS, MAX_MOVERS, TrackedShape, format_movers, mover_inputs
from ..model.obstacles import Circle
from ..model.params import MOVERS
from .clearance import obstacle_name

__all__ = ["MOVERS_UNIT", "MoversUnit", "PathSource", "shape_of", "with_movers"]

#: the unit's name in the system (its columns are ``movers.NAME.x`` ...)
MOVERS_UNIT = "movers"
_UNITS = {f: v.unit for f, v in zip(INPUT_FIELDS, MOVER_INPUTS, strict=False)}


def shape_of(obstacle, index=0):
    """The :class:`~mamr_cosim.model.movers.TrackedShape` of an obstacle (its name, circle or box)."""
    name = obstacle_name(obstacle, index)
    if isinstance(obstacle, Circle):
        return TrackedShape(name, "circle", (obstacle.r,))
    return TrackedShape(name, "box", (obstacle.w, obstacle.h))


class PathSource:
    """Samples obstacles where they are (their path), the velocity from successive samples.

    Parameters
    ----------
    obstacles : sequence of Circle or Box
        The movers (any: a path, a constant velocity).
    """

    def __init__(self, obstacles):
        self.obstacles = tuple(obstacles)
        self._last = None

    def start(self, t):
        """Forget the previous sample (the first one has no velocity)."""
        self._last = None

    def sample(self, t):
        """``(x, y, theta, vx, vy)`` of every obstacle at ``t`` [s]."""
        poses = [o.pose(t) for o in self.obstacles]
        last, self._last = self._last, (t, poses)
        if last is None or t <= last[0]:
            return [(*p, 0.0, 0.0) for p in poses]
        dt = t - last[0]
        return [(x, y, th, (x - x0) / dt, (y - y0) / dt) for (x, y, th), (x0, y0, _) in zip(poses, last[1],
                                                                                            strict=True)]


class MoversUnit(Unit):
    """Outputs the tracked movers' poses and velocity estimates, sampled at each step.

    Parameters
    ----------
    shapes : sequence of TrackedShape
        The movers (names and shapes), at most :data:`~mamr_cosim.model.movers.MAX_MOVERS`.
    source : object
        ``start(t)`` and ``sample(t)`` -> ``[(x, y, theta, vx, vy), ...]`` in the order of
        ``shapes``, or None while it cannot say yet (the NatNet bodies before the plant's
        pose source connected: the first outputs are then read once every unit started);
        :class:`PathSource`, or the NatNet pose source's obstacle bodies.  ``measured``
        (an attribute, default False): its poses are measurements, and the run's
        clearance watch reads them (a path source's obstacles are watched at their true
        pose instead).
    name : str, optional
        The unit's name.
    """

    can_reset = True

    def __init__(self, shapes, source, name=MOVERS_UNIT):
        self.shapes = list(shapes)
        if len(self.shapes) > MAX_MOVERS:
            raise ConfigError(f"{len(self.shapes)} tracked movers; the controller has inputs "
                              f"for {MAX_MOVERS}")
        self.source, self.name = source, name
        self._names = [f"{s.name}.{f}" for s in self.shapes for f in INPUT_FIELDS]
        self._values = [0.0] * len(self._names)
        self._picks = []
        self._due = None

    @property
    def measured(self):
        """Whether the poses are measurements (the rig's): the clearance watch reads them."""
        return bool(getattr(self.source, "measured", False))

    def variables(self):
        """``NAME.x``, ``.y``, ``.theta``, ``.vx``, ``.vy`` of every mover (outputs)."""
        return {n: Variable(n, "Real", "output", _UNITS[n.rsplit(".", 1)[1]], "tracked mover")
                for n in self._names}

    def start(self, start_time, parameters):
        """Sample the movers at ``start_time`` (no parameters)."""
        self.check_names(parameters, "parameter")
        self.source.start(start_time)
        self._take(start_time)

    def reset(self, start_time, parameters):
        """As :meth:`start`."""
        self.start(start_time, parameters)

    def bind(self, inputs, outputs):
        """Fix the outputs returned, in order (no inputs)."""
        self.check_names(inputs, "input")
        self.check_names(outputs, "output")
        super().bind(inputs, outputs)
        self._picks = [self._names.index(n) for n in outputs]

    def set_inputs(self, values):
        """No inputs."""

    def do_step(self, t, h):
        """Sample the movers at ``t`` (what the controller sees at ``t``)."""
        self._take(t)

    def _take(self, t):
        rows = self.source.sample(t)
        self._due = t if rows is None else None
        if rows is not None:
            self._values = [float(v) for row in rows for v in row]

    def get_outputs(self):
        """The bound outputs' values."""
        if self._due is not None:
            self._take(self._due)
        return [self._values[i] for i in self._picks]


def with_movers(system, shapes, source):
    """``system`` with a :class:`MoversUnit` of ``shapes`` feeding the controller's mover inputs.

    Parameters
    ----------
    system : SystemDescription
        The loop (its controller gets the ``movers`` parameter and the inputs).
    shapes : sequence of TrackedShape
        The movers.
    source : object
        What :class:`MoversUnit` samples.

    Returns
    -------
    SystemDescription
    """
    if MOVERS_UNIT in system.units:
        raise ConfigError(f"the system already has a unit named '{MOVERS_UNIT}'")
    unit = MoversUnit(shapes, source)
    wires = tuple(f"{MOVERS_UNIT}.{s.name}.{f} -> controller.{i}"
                  for k, s in enumerate(unit.shapes, start=1) for f, i in zip(INPUT_FIELDS, mover_inputs(k),
                                                                              strict=True))
    params = dict(system.parameters)
    params["controller"] = {**params.get("controller", {}), MOVERS.name: format_movers(unit.shapes)}
    return system.replace(units={**system.units, MOVERS_UNIT: unit}, parameters=params,
                          connections=tuple(system.connections) + wires,
                          order=(MOVERS_UNIT, *system.order))
