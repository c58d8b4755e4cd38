"""Tracked moving obstacles: their shapes are a parameter, their pose and velocity are inputs.

A mover whose future is not known (a cart in the lab, a mover following a path the
controller is not told) reaches the controller as it would on the rig: its shape once, as
the ``movers`` parameter (:data:`~mamr_cosim.model.params.MOVERS`,
``"NAME:circle:R;NAME:box:W,H"``, at most :data:`MAX_MOVERS`), and at every step its
current pose and a velocity estimate as the inputs ``mover<k>_x``, ``_y``, ``_theta``,
``_vx``, ``_vy`` (:func:`mover_inputs`; ``k`` from 1, in the order of the parameter).  The
supervisor's yield rule (:mod:`~.yielding`) predicts each one from there at that constant
velocity (:func:`tracked_obstacle`), as it predicts a mover given by its spec.
"""

import math

from .obstacles import Box, Circle, ObstacleError

__all__ = ["INPUT_FIELDS", "MAX_MOVERS", "TrackedShape", "format_movers", "mover_inputs", "parse_movers",
           "parse_shape", "tracked_obstacle"]

#: how many tracked movers the controller has inputs for
MAX_MOVERS = 4
#: the inputs of one tracked mover, in order: pose [m, m, rad] and velocity estimate [m/s]
INPUT_FIELDS = ("x", "y", "theta", "vx", "vy")


def mover_inputs(k):
    """Names of the inputs of the ``k``-th tracked mover (from 1): ``mover<k>_x``, ... ``_vy``."""
    return tuple(f"mover{k}_{f}" for f in INPUT_FIELDS)


class TrackedShape:
    """A tracked body's name and shape (no pose: that comes from the inputs or the frames).

    Parameters
    ----------
    name : str
        The body's name (a NatNet rigid body's, or the obstacle's).
    kind : str
        ``"circle"`` or ``"box"``.
    size : tuple
        ``(r,)`` or ``(w, h)`` [m] (a box's length along its heading and width across it).
    """

    def __init__(self, name, kind, size):
        self.name, self.kind, self.size = str(name), kind, tuple(float(v) for v in size)
        self.obstacle(0.0, 0.0, 0.0)          # checks the size

    def obstacle(self, x, y, theta, vx=0.0, vy=0.0, t=0.0):
        """The obstacle of this shape at pose ``(x, y, theta)`` at time ``t``, moving at ``(vx, vy)``.

        Parameters
        ----------
        x, y, theta : float
            Pose at ``t`` [m, m, rad].
        vx, vy : float, optional
            Velocity [m/s] (kept from ``t`` on).
        t : float, optional
            The time of the pose [s] (the obstacle's clock is the controller's).
        """
        x0, y0 = x - vx * t, y - vy * t
        if self.kind == "circle":
            return Circle(x0, y0, self.size[0], vx, vy, name=self.name)
        return Box(x0, y0, self.size[0], self.size[1], math.degrees(theta), vx, vy, name=self.name)

    def spec(self):
        """``NAME:circle:R`` or ``NAME:box:W,H``."""
        return f"{self.name}:{self.kind}:" + ",".join(repr(v) for v in self.size)

    def __eq__(self, other):
        return isinstance(other, TrackedShape) and (self.name, self.kind, self.size) == (
            other.name, other.kind, other.size)

    def __repr__(self):
        return f"TrackedShape({self.spec()!r})"


_SIZES = {"circle": (1, "circle:R"), "box": (2, "box:W,H")}


def parse_shape(name, text):
    """A :class:`TrackedShape` from ``circle:R`` or ``box:W,H`` [m].

    Parameters
    ----------
    name : str
        The body's name.
    text : str
        The shape.

    Raises
    ------
    ObstacleError
        One line: an unknown shape, a wrong count, a value that is not a positive number.
    """
    kind, _, rest = str(text).strip().partition(":")
    kind = kind.lower()
    if kind not in _SIZES:
        raise ObstacleError(f"tracked body '{name}': unknown shape '{text}' (use circle:R or box:W,H)")
    count, form = _SIZES[kind]
    try:
        size = [float(v) for v in rest.split(",")] if rest else []
    except ValueError:
        raise ObstacleError(f"tracked body '{name}': shape '{text}' has a value that is not a number"
                            ) from None
    if len(size) != count:
        raise ObstacleError(f"tracked body '{name}': shape '{text}' must be {form}")
    if not all(math.isfinite(v) and v > 0.0 for v in size):
        raise ObstacleError(f"tracked body '{name}': shape '{text}' must have positive sizes")
    return TrackedShape(name, kind, size)


def parse_movers(text, sep=";"):
    """The tracked shapes of a ``movers`` parameter (``"NAME:circle:R;NAME:box:W,H"``).

    Parameters
    ----------
    text : str
        Entries ``NAME:SHAPE`` joined by ``sep``; blank for none.
    sep : str, optional
        The separator (``","`` cannot be one: a box's size has a comma).

    Returns
    -------
    list of TrackedShape

    Raises
    ------
    ObstacleError
        A bad entry, a name twice, more than :data:`MAX_MOVERS`.
    """
    out = []
    for entry in str(text or "").split(sep):
        if not entry.strip():
            continue
        name, colon, shape = entry.strip().partition(":")
        if not colon or not name:
            raise ObstacleError(f"tracked body '{entry}' must be NAME:circle:R or NAME:box:W,H")
        if any(s.name == name for s in out):
            raise ObstacleError(f"tracked body '{name}' is named twice")
        out.append(parse_shape(name, shape))
    if len(out) > MAX_MOVERS:
        raise ObstacleError(f"{len(out)} tracked bodies; the controller has inputs for {MAX_MOVERS}")
    return out


def format_movers(shapes):
    """The ``movers`` parameter of ``shapes`` (:func:`parse_movers` reads it back)."""
    return ";".join(s.spec() for s in shapes)


def tracked_obstacle(shape, values, t):
    """The obstacle a tracked mover's inputs describe at time ``t``.

    Parameters
    ----------
    shape : TrackedShape
        Its shape.
    values : sequence of float
        ``(x, y, theta, vx, vy)``, its inputs.
    t : float
        Time of the pose [s].
    """
    x, y, th, vx, vy = (float(v) for v in values)
    return shape.obstacle(x, y, th, vx, vy, t)
