"""Waypoints of a parking manoeuvre: ``"x,y,deg[,dir];..."`` to ``(x, y, theta, direction)``."""

import math

_DIRECTIONS = {"": 0, "auto": 0, "f": 1, "fwd": 1, "forward": 1, "+1": 1, "1": 1,
               "b": -1, "back": -1, "backward": -1, "-1": -1}

#: x_f, y_f, theta_f when no waypoints are given: the target of the paper's first experiment
DEFAULT_TARGET = (2.0, 0.0, 0.0)


def parse_waypoints(text):
    """Parse ``"x,y,deg[,dir];..."`` (metres, degrees) into waypoints.

    ``dir`` is ``fwd``, ``back`` or omitted (chosen from where the target lies).
    Returns a list of ``(x, y, theta_rad, direction)`` with direction in {-1, 0, 1}.
    """
    points = []
    for k, item in enumerate(p for p in text.replace(" ", "").split(";") if p):
        parts = item.split(",")
        if len(parts) not in (3, 4):
            raise ValueError(f"waypoint {k + 1} '{item}' must be x,y,deg or x,y,deg,fwd|back")
        try:
            x, y, deg = (float(v) for v in parts[:3])
        except ValueError:
            raise ValueError(f"waypoint {k + 1} '{item}' has a value that is not a number") from None
        if not all(math.isfinite(v) for v in (x, y, deg)):
            raise ValueError(f"waypoint {k + 1} '{item}' must be finite")
        direction = parts[3].lower() if len(parts) == 4 else ""
        if direction not in _DIRECTIONS:
            raise ValueError(f"waypoint {k + 1} direction '{parts[3]}' must be fwd or back")
        points.append((x, y, math.radians(deg), _DIRECTIONS[direction]))
    return points


def format_waypoints(points):
    """Inverse of :func:`parse_waypoints`."""
    names = {0: "", 1: ",fwd", -1: ",back"}
    return ";".join(f"{x:.17g},{y:.17g},{math.degrees(t):.17g}{names[d]}"
                    for x, y, t, d in points)
