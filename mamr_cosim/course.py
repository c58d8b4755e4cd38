"""An obstacle course: random starts, targets and obstacles for a sweep, routes there by construction.

A sweep file's ``[[course]]`` tables (docs/sweeps.md) each declare a set of ``samples``
draws.  A draw is a start and a target on a floor (headings uniform, at least
``separation`` apart), ``on_path`` fixed obstacles centred on the straight start-target
segment and ``others`` more anywhere on the floor (circles and boxes at any heading), and
``movers``: circles at a constant velocity crossing the straight segment.  Draw ``k`` of set
``s`` comes from ``numpy.random.default_rng([seed, s, k])`` alone, so a draw is the same
whatever the size of the sets.  A draw is drawn again (up to ``tries`` times) when

- a fixed obstacle comes within ``clearance`` of the disc that holds the robot's footprint
  at any heading (radius :func:`footprint_radius`) about the start or the target;
- a mover's straight track over ``[0, horizon]`` passes within ``clearance`` of those discs
  (a mover never meets the robot standing at its start or parked on its target);
- :func:`route_exists` finds no route: the planner-independent check that the disc of
  the footprint's radius plus the clearance can move from the start to the target without
  meeting a fixed obstacle, over a grid of cell centres (``grid`` apart) whose clearance is
  kept with half a cell diagonal to spare, so the segments between neighbouring free
  centres keep it too (the distance is 1-Lipschitz).  A robot that can turn in place
  within that disc (the controller's turn in place pivots about a wheel inside it) can then
  follow the route; whether the planner, which makes only the controller's own legs, finds
  one is what the course measures.
"""

import math
from dataclasses import dataclass

from .errors import ConfigError
from .model.obstacles import DEFAULT_FOOTPRINT, Box, Circle

__all__ = ["CourseSet", "Draw", "course_set", "draw", "footprint_radius", "obstacle_distance",
           "route_exists", "spec_of"]

#: the keys of a ``[[course]]`` table and their defaults
DEFAULTS = {"name": "course", "samples": 1, "floor": (0.0, 0.0, 5.0, 3.0), "separation": 1.5, "on_path": 1,
            "others": (0, 3), "circle_radius": (0.1, 0.4), "box_side": (0.2, 1.0), "circles": 0.5,
            "movers": (0, 0), "mover_radius": (0.15, 0.25), "mover_speed": (0.1, 0.3),
            "mover_time": (1.0, 6.0), "mover_angle": 30.0, "paired": True, "tries": 1000}


@dataclass(frozen=True)
class CourseSet:
    """One ``[[course]]`` table: how its draws are made.

    Attributes
    ----------
    name : str
        The set's name (the rows' ``course`` column).
    samples : int
        Number of draws.
    floor : tuple
        ``(x_min, y_min, x_max, y_max)`` [m] of the starts, targets and obstacle centres.
    separation : float
        Smallest start-target distance [m].
    on_path : int
        Fixed obstacles centred on the straight segment (at 30-70 % of its length).
    others : tuple
        ``(lo, hi)``: the number of further fixed obstacles anywhere, uniform whole numbers.
    circle_radius, box_side : tuple
        ``(lo, hi)`` [m] of a circle's radius and of each side of a box.
    circles : float
        Probability that a fixed obstacle is a circle (else a box at a uniform heading).
    movers : tuple
        ``(lo, hi)``: the number of moving circles.
    mover_radius, mover_speed : tuple
        ``(lo, hi)`` [m], [m/s].
    mover_time : tuple
        ``(lo, hi)`` [s]: when the mover's centre crosses the straight segment.
    mover_angle : float
        Largest angle [deg] of the mover's track from the segment's normal.
    paired : bool
        Every draw is also run without any obstacle (the next row, the same ``pair``).
    tries : int
        Draws made before giving up on one (a :class:`ConfigError`).
    """

    name: str = "course"
    samples: int = 1
    floor: tuple = (0.0, 0.0, 5.0, 3.0)
    separation: float = 1.5
    on_path: int = 1
    others: tuple = (0, 3)
    circle_radius: tuple = (0.1, 0.4)
    box_side: tuple = (0.2, 1.0)
    circles: float = 0.5
    movers: tuple = (0, 0)
    mover_radius: tuple = (0.15, 0.25)
    mover_speed: tuple = (0.1, 0.3)
    mover_time: tuple = (1.0, 6.0)
    mover_angle: float = 30.0
    paired: bool = True
    tries: int = 1000

    @property
    def rows(self):
        """Rows the set gives (two per draw when paired)."""
        return self.samples * (2 if self.paired else 1)

    def describe(self):
        """The settings as plain values (the sweep's manifest and fingerprint)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Draw:
    """One draw of a course: poses in degrees, obstacles as objects.

    Attributes
    ----------
    start, target : tuple
        ``(x, y, deg)``.
    fixed : tuple of Circle or Box
    movers : tuple of Circle
        At a constant velocity.
    tries : int
        Draws it took.
    """

    start: tuple
    target: tuple
    fixed: tuple
    movers: tuple
    tries: int = 1

    @property
    def obstacles(self):
        """Every obstacle, fixed first."""
        return self.fixed + self.movers

    @property
    def specs(self):
        """The obstacles' specs joined by ``;`` (the rows' ``obstacles`` column)."""
        return ";".join(spec_of(o) for o in self.obstacles)


def spec_of(obstacle):
    """The shortest spec that parses back to exactly ``obstacle`` (``circle:1.5,0.2,0.3@0.1,0.0``)."""
    if isinstance(obstacle, Circle):
        values = (obstacle.x, obstacle.y, obstacle.r)
    else:
        values = (obstacle.x, obstacle.y, obstacle.w, obstacle.h, obstacle.deg)
    text = ("circle:" if isinstance(obstacle, Circle) else "box:") + ",".join(repr(float(v)) for v in values)
    return text + (f"@{float(obstacle.vx)!r},{float(obstacle.vy)!r}" if obstacle.vx or obstacle.vy else "")


def _pair(value, where, whole=False):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value, value]
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ConfigError(f"{where} must be [low, high] (or one number)")
    lo, hi = value
    if whole and not all(float(v).is_integer() for v in value):
        raise ConfigError(f"{where} must be whole numbers (got {value})")
    if not 0 <= lo <= hi:
        raise ConfigError(f"{where} must be [low, high] with 0 <= low <= high (got {value})")
    return (int(lo), int(hi)) if whole else (float(lo), float(hi))


def course_set(table, where="[[course]]"):
    """A :class:`CourseSet` from a ``[[course]]`` table, every key checked.

    Parameters
    ----------
    table : dict
        The TOML table.
    where : str
        How error messages name it.

    Raises
    ------
    ConfigError
        An unknown key, a wrong type or range, an empty floor, radii or sides not positive.
    """
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table")
    unknown = set(table) - set(DEFAULTS)
    if unknown:
        raise ConfigError(f"{where} has no key {', '.join(sorted(unknown))}; known: {', '.join(DEFAULTS)}")
    out = {}
    for key, value in table.items():
        at = f"{where}.{key}"
        if key == "name":
            if not isinstance(value, str) or not value.strip() or "," in value:
                raise ConfigError(f"{at} must be a name (text without commas)")
        elif key in ("samples", "on_path", "tries"):
            least = 0 if key == "on_path" else 1
            if not isinstance(value, int) or isinstance(value, bool) or value < least:
                raise ConfigError(f"{at} must be a whole number >= {least} (got {value!r})")
        elif key == "paired":
            if not isinstance(value, bool):
                raise ConfigError(f"{at} must be true or false")
        elif key == "floor":
            if (not isinstance(value, list) or len(value) != 4
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
                    or not (value[0] < value[2] and value[1] < value[3])):
                raise ConfigError(f"{at} must be [x_min, y_min, x_max, y_max] with min < max")
            value = tuple(float(v) for v in value)
        elif key in ("others", "movers"):
            value = _pair(value, at, whole=True)
        elif key in ("circle_radius", "box_side", "mover_radius", "mover_speed", "mover_time"):
            value = _pair(value, at)
            if key != "mover_time" and value[0] <= 0:
                raise ConfigError(f"{at} must be positive (got {list(value)})")
        else:   # separation, circles, mover_angle
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0:
                raise ConfigError(f"{at} must be a number >= 0 (got {value!r})")
            if key == "circles" and value > 1:
                raise ConfigError(f"{at} is a probability, 0 to 1 (got {value})")
            value = float(value)
        out[key] = value
    return CourseSet(**out)


def footprint_radius(footprint=DEFAULT_FOOTPRINT):
    """The radius [m] of the disc about the centre of mass that holds the footprint at any heading."""
    return max(math.hypot(x, y) for x in (footprint.x_min, footprint.x_max)
               for y in (footprint.y_min, footprint.y_max))


def obstacle_distance(px, py, obstacle):
    """Distance [m] from points to a fixed obstacle's outline (0 inside), vectorised over numpy arrays.

    Parameters
    ----------
    px, py : float or numpy.ndarray
        The points.
    obstacle : Circle or Box
        At its pose at time 0.
    """
    import numpy as np

    dx, dy = np.asarray(px, float) - obstacle.x, np.asarray(py, float) - obstacle.y
    if isinstance(obstacle, Circle):
        return np.maximum(np.hypot(dx, dy) - obstacle.r, 0.0)
    c, s = math.cos(math.radians(obstacle.deg)), math.sin(math.radians(obstacle.deg))
    along, across = c * dx + s * dy, -s * dx + c * dy
    return np.hypot(np.maximum(np.abs(along) - obstacle.w / 2, 0.0),
                    np.maximum(np.abs(across) - obstacle.h / 2, 0.0))


def route_exists(start, target, obstacles, clearance=0.05, footprint=DEFAULT_FOOTPRINT, grid=0.05):
    """Whether the footprint's disc grown by ``clearance`` can move from ``start`` to ``target``.

    Independent of the planner: the floor around the start, the target and the obstacles
    (with room to go round them all) is a grid of cell centres ``grid`` apart; a centre is
    free when its distance to every fixed obstacle is at least the disc's radius plus half
    a cell diagonal; the route exists when the start's and the target's cells are in one
    8-connected component of free cells (and both poses are free themselves).

    Parameters
    ----------
    start, target : tuple
        ``(x, y, ...)`` [m]; headings are not needed (the disc holds every heading).
    obstacles : sequence of Circle or Box
        The fixed obstacles.
    clearance : float
        The clearance to keep [m].
    footprint : Footprint
    grid : float
        The cell size [m].

    Returns
    -------
    bool
    """
    import numpy as np
    from scipy import ndimage

    need = footprint_radius(footprint) + clearance
    ends = [(float(p[0]), float(p[1])) for p in (start, target)]
    if any(obstacle_distance(x, y, o) < need for x, y in ends for o in obstacles):
        return False
    if not obstacles:
        return True
    reach = [max(o.r, 0.0) if isinstance(o, Circle) else math.hypot(o.w, o.h) / 2 for o in obstacles]
    xs = [x for x, _ in ends] + [o.x - r for o, r in zip(obstacles, reach, strict=True)]
    xs += [o.x + r for o, r in zip(obstacles, reach, strict=True)]
    ys = [y for _, y in ends] + [o.y - r for o, r in zip(obstacles, reach, strict=True)]
    ys += [o.y + r for o, r in zip(obstacles, reach, strict=True)]
    pad = need + 3 * grid
    x0, y0 = min(xs) - pad, min(ys) - pad
    nx, ny = int(math.ceil((max(xs) + pad - x0) / grid)) + 1, int(math.ceil((max(ys) + pad - y0) / grid)) + 1
    gx, gy = np.meshgrid(x0 + grid * np.arange(nx), y0 + grid * np.arange(ny), indexing="ij")
    free = np.ones(gx.shape, bool)
    for o in obstacles:
        free &= obstacle_distance(gx, gy, o) >= need + grid * math.sqrt(0.5)
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), int))
    cells = []
    for x, y in ends:
        # the free cell nearest the pose (the segment to it keeps the clearance: both within half a diagonal)
        i, j = int(round((x - x0) / grid)), int(round((y - y0) / grid))
        near = [(abs(gx[a, b] - x) + abs(gy[a, b] - y), labels[a, b]) for a in (i - 1, i, i + 1)
                for b in (j - 1, j, j + 1) if 0 <= a < nx and 0 <= b < ny and labels[a, b]
                and math.hypot(gx[a, b] - x, gy[a, b] - y) <= grid * math.sqrt(0.5)]
        if not near:
            return False
        cells.append(min(near)[1])
    return cells[0] == cells[1]


def _track_distance(px, py, mover, horizon):
    """Smallest distance from a point to a constant-velocity mover's centre over ``[0, horizon]``."""
    vx, vy = mover.vx, mover.vy
    v2 = vx * vx + vy * vy
    t = 0.0 if v2 == 0 else min(max(((px - mover.x) * vx + (py - mover.y) * vy) / v2, 0.0), horizon)
    return math.hypot(mover.x + vx * t - px, mover.y + vy * t - py)


def _mm(v):
    """A drawn length [m] (or speed [m/s]) to the millimetre: short, exact specs."""
    return round(float(v), 3)


def _pose(rng, floor):
    xa, ya, xb, yb = floor
    return _mm(rng.uniform(xa, xb)), _mm(rng.uniform(ya, yb)), round(float(rng.uniform(-180.0, 180.0)), 1)


def _fixed(rng, spec, x, y):
    if rng.random() < spec.circles:
        return Circle(_mm(x), _mm(y), _mm(rng.uniform(*spec.circle_radius)))
    w, h = (_mm(rng.uniform(*spec.box_side)) for _ in range(2))
    return Box(_mm(x), _mm(y), w, h, round(float(rng.uniform(-180.0, 180.0)), 1))


def _mover(rng, spec, start, target):
    sx, sy, tx, ty = start[0], start[1], target[0], target[1]
    f = float(rng.uniform(0.3, 0.7))
    cx, cy = sx + f * (tx - sx), sy + f * (ty - sy)
    normal = math.atan2(ty - sy, tx - sx) + math.pi / 2 * (1 if rng.random() < 0.5 else -1)
    heading = normal + math.radians(float(rng.uniform(-spec.mover_angle, spec.mover_angle)))
    speed, when = float(rng.uniform(*spec.mover_speed)), float(rng.uniform(*spec.mover_time))
    vx, vy = _mm(speed * math.cos(heading)), _mm(speed * math.sin(heading))
    r = _mm(rng.uniform(*spec.mover_radius))
    return Circle(_mm(cx - vx * when), _mm(cy - vy * when), r, vx, vy)


def draw(spec, seed, set_index, k, clearance=0.05, horizon=120.0, footprint=DEFAULT_FOOTPRINT):
    """Draw ``k`` of the set ``spec`` (the ``set_index``-th of the sweep file).

    Parameters
    ----------
    spec : CourseSet
    seed : int
        The sweep's seed.
    set_index, k : int
        Which set and which of its draws.
    clearance : float
        The clearance the plan keeps [m] (the sweep's).
    horizon : float
        How long the movers' tracks are checked [s] (the sweep's ``stop_time``).
    footprint : Footprint

    Returns
    -------
    Draw

    Raises
    ------
    ConfigError
        No acceptable draw within ``spec.tries``.
    """
    import numpy as np

    rng = np.random.default_rng([int(seed), int(set_index), int(k)])
    xa, ya, xb, yb = spec.floor
    need = footprint_radius(footprint) + clearance
    for attempt in range(1, spec.tries + 1):
        start, target = _pose(rng, spec.floor), _pose(rng, spec.floor)
        if math.hypot(target[0] - start[0], target[1] - start[1]) < spec.separation:
            continue
        fixed = []
        for _ in range(spec.on_path):
            f = float(rng.uniform(0.3, 0.7))
            fixed.append(_fixed(rng, spec, start[0] + f * (target[0] - start[0]),
                                start[1] + f * (target[1] - start[1])))
        for _ in range(int(rng.integers(spec.others[0], spec.others[1] + 1))):
            fixed.append(_fixed(rng, spec, float(rng.uniform(xa, xb)), float(rng.uniform(ya, yb))))
        movers = [_mover(rng, spec, start, target)
                  for _ in range(int(rng.integers(spec.movers[0], spec.movers[1] + 1)))]
        if any(_track_distance(p[0], p[1], m, horizon) - m.r < need for m in movers for p in (start, target)):
            continue
        if not route_exists(start, target, fixed, clearance, footprint):
            continue
        return Draw(start, target, tuple(fixed), tuple(movers), attempt)
    raise ConfigError(f"course '{spec.name}': no draw {k} with a route in {spec.tries} tries; "
                      f"make the floor larger or the obstacles fewer or smaller")
