"""Obstacles on the floor, the robot's footprint, and the exact clearance between them.

Pure Python on the standard library (it runs inside the controller FMU).  An obstacle is a
:class:`Circle` (centre, radius) or a :class:`Box` (centre, length along its heading, width
across it, heading), fixed or moving: at a constant velocity, or along a path of
``(t, x, y, theta)`` rows interpolated linearly (the centre and the heading; the ends are
held).  :func:`parse_obstacle` reads the command-line spec (``circle:X,Y,R``,
``circle:X,Y,R@VX,VY``, ``box:X,Y,W,H,DEG``, ``box:...@VX,VY``).

The robot's :class:`Footprint` is a rectangle in the body frame (x forward, y left, about
the centre of mass).  :func:`clearance` is the exact signed distance between the footprint
at a pose and an obstacle: positive the gap, negative the depth of the overlap (the
smallest translation that separates them).  :func:`swept_clearance` predicts a motion at a
constant body twist over a short horizon and samples it so that its result is at most
``spacing / 2`` above the true smallest clearance of the swept footprint.
"""

import math
from bisect import bisect_right
from dataclasses import dataclass

from .geometry import wrap_angle
from .params import ParameterError


class ObstacleError(ParameterError):
    """An obstacle spec or a footprint that cannot be used (one line, exit 2 on the command line)."""


@dataclass(frozen=True)
class Footprint:
    """The robot's outline: a rectangle in the body frame about the centre of mass [m].

    Parameters
    ----------
    x_min, x_max : float
        Rear and front edges along the heading (default -0.15, +0.20: the body and all
        three wheels).
    y_min, y_max : float
        Right and left edges (default -0.13, +0.13).
    """

    x_min: float = -0.15
    x_max: float = 0.20
    y_min: float = -0.13
    y_max: float = 0.13

    def __post_init__(self):
        for name in ("x_min", "x_max", "y_min", "y_max"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ObstacleError(f"footprint {name} must be a finite number (got {v!r})")
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ObstacleError(f"footprint must have x_min < x_max and y_min < y_max (got {self})")

    @property
    def corners(self):
        """The four corners in the body frame, counter-clockwise from the rear right."""
        return ((self.x_min, self.y_min), (self.x_max, self.y_min),
                (self.x_max, self.y_max), (self.x_min, self.y_max))

    @property
    def radius(self):
        """Largest distance of a footprint point from the centre of mass [m]."""
        return max(math.hypot(cx, cy) for cx, cy in self.corners)

    def world_corners(self, x, y, th):
        """The corners at pose ``(x, y, th)`` in the world frame.

        Parameters
        ----------
        x, y, th : float
            Pose of the centre of mass [m, m, rad].
        """
        c, s = math.cos(th), math.sin(th)
        return [(x + c * bx - s * by, y + s * bx + c * by) for bx, by in self.corners]


#: the footprint of the issue: x from -0.15 to +0.20 m, y from -0.13 to +0.13 m
DEFAULT_FOOTPRINT = Footprint()


@dataclass(frozen=True)
class Circle:
    """A circular obstacle.

    Parameters
    ----------
    x, y : float
        Centre at time 0 [m].
    r : float
        Radius [m], positive.
    vx, vy : float
        Constant velocity [m/s] (0: fixed unless ``path`` is given).
    path : tuple
        ``(t, x, y, theta)`` rows in increasing ``t`` [s, m, m, rad]: the centre follows
        them (linear interpolation, held before the first and after the last); replaces
        ``x``, ``y`` and the velocity.
    name : str
        A name (the trajectory's ``obstacle.NAME`` columns).
    """

    x: float
    y: float
    r: float
    vx: float = 0.0
    vy: float = 0.0
    path: tuple = ()
    name: str = ""

    def __post_init__(self):
        _check_numbers(self, ("x", "y", "r", "vx", "vy"))
        if self.r <= 0.0:
            raise ObstacleError(f"circle radius must be positive (got {self.r!r})")
        object.__setattr__(self, "path", _check_path(self.path))

    @property
    def moving(self):
        """Whether the obstacle moves."""
        return bool(self.path) or self.vx != 0.0 or self.vy != 0.0

    def pose(self, t=0.0):
        """``(x, y, theta)`` of the centre at time ``t`` [s]."""
        return _pose(self, 0.0, t)

    def at(self, t=0.0):
        """The fixed circle where this one is at time ``t`` [s]."""
        x, y, _ = self.pose(t)
        return Circle(x, y, self.r, name=self.name)

    @property
    def speed(self):
        """Largest speed of any point of the obstacle [m/s]."""
        return _path_speed(self.path, self.r) if self.path else math.hypot(self.vx, self.vy)


@dataclass(frozen=True)
class Box:
    """A rectangular obstacle.

    Parameters
    ----------
    x, y : float
        Centre at time 0 [m].
    w, h : float
        Length along its heading and width across it [m], positive.
    deg : float
        Heading [deg].
    vx, vy : float
        Constant velocity [m/s] (0: fixed unless ``path`` is given).
    path : tuple
        ``(t, x, y, theta)`` rows in increasing ``t`` [s, m, m, rad]: the centre and the
        heading follow them (``theta`` replaces ``deg``); see :class:`Circle`.
    name : str
        A name (the trajectory's ``obstacle.NAME`` columns).
    """

    x: float
    y: float
    w: float
    h: float
    deg: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    path: tuple = ()
    name: str = ""

    def __post_init__(self):
        _check_numbers(self, ("x", "y", "w", "h", "deg", "vx", "vy"))
        if self.w <= 0.0 or self.h <= 0.0:
            raise ObstacleError(f"box size must be positive (got w={self.w!r}, h={self.h!r})")
        object.__setattr__(self, "path", _check_path(self.path))

    @property
    def moving(self):
        """Whether the obstacle moves."""
        return bool(self.path) or self.vx != 0.0 or self.vy != 0.0

    def pose(self, t=0.0):
        """``(x, y, theta)`` of the centre and heading at time ``t`` [s]."""
        return _pose(self, math.radians(self.deg), t)

    def at(self, t=0.0):
        """The fixed box where this one is at time ``t`` [s]."""
        x, y, th = self.pose(t)
        return Box(x, y, self.w, self.h, math.degrees(th), name=self.name)

    def corners(self, t=0.0):
        """The four corners at time ``t``, counter-clockwise."""
        x, y, th = self.pose(t)
        c, s = math.cos(th), math.sin(th)
        hw, hh = 0.5 * self.w, 0.5 * self.h
        return [(x + c * bx - s * by, y + s * bx + c * by)
                for bx, by in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))]

    @property
    def speed(self):
        """Largest speed of any point of the obstacle [m/s]."""
        r = 0.5 * math.hypot(self.w, self.h)
        return _path_speed(self.path, r) if self.path else math.hypot(self.vx, self.vy)


def _check_numbers(obj, names):
    for name in names:
        v = getattr(obj, name)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ObstacleError(f"{type(obj).__name__.lower()} {name} must be a finite number (got {v!r})")


def _check_path(path):
    rows = tuple(tuple(float(v) for v in row) for row in path)
    for k, row in enumerate(rows):
        if len(row) != 4 or not all(math.isfinite(v) for v in row):
            raise ObstacleError(f"obstacle path row {k + 1} must be 4 finite numbers t,x,y,theta (got {row})")
        if k and row[0] <= rows[k - 1][0]:
            raise ObstacleError(f"obstacle path times must increase (row {k + 1}: t={row[0]:g})")
    return rows


def _pose(obs, theta0, t):
    rows = obs.path
    if not rows:
        return obs.x + obs.vx * t, obs.y + obs.vy * t, theta0
    if t <= rows[0][0]:
        return rows[0][1:]
    if t >= rows[-1][0]:
        return rows[-1][1:]
    k = bisect_right([r[0] for r in rows], t)
    t0, x0, y0, a0 = rows[k - 1]
    t1, x1, y1, a1 = rows[k]
    f = (t - t0) / (t1 - t0)
    return x0 + f * (x1 - x0), y0 + f * (y1 - y0), a0 + f * wrap_angle(a1 - a0)


def _path_speed(rows, r):
    speed = 0.0
    for (t0, x0, y0, a0), (t1, x1, y1, a1) in zip(rows, rows[1:], strict=False):
        speed = max(speed, (math.hypot(x1 - x0, y1 - y0) + r * abs(wrap_angle(a1 - a0))) / (t1 - t0))
    return speed


_SHAPES = {"circle": (Circle, 3, "circle:X,Y,R"), "box": (Box, 5, "box:X,Y,W,H,DEG")}


def parse_obstacle(spec, name=""):
    """Read one obstacle spec: ``circle:X,Y,R``, ``box:X,Y,W,H,DEG``, each optionally ``@VX,VY``.

    Parameters
    ----------
    spec : str
        The spec (metres, degrees, metres per second).
    name : str, optional
        The obstacle's name.

    Returns
    -------
    Circle or Box

    Raises
    ------
    ObstacleError
        One line naming the spec: an unknown shape, a wrong count of numbers, a value that
        is not a finite number, a zero or negative size.
    """
    text = str(spec).strip().replace(" ", "")
    kind, _, rest = text.partition(":")
    if kind.lower() not in _SHAPES:
        raise ObstacleError(f"obstacle '{spec}' must be circle:X,Y,R or box:X,Y,W,H,DEG (optionally @VX,VY)")
    cls, count, form = _SHAPES[kind.lower()]
    shape, at, velocity = rest.partition("@")
    try:
        values = [float(v) for v in shape.split(",")] if shape else []
        vel = [float(v) for v in velocity.split(",")] if at else [0.0, 0.0]
    except ValueError:
        raise ObstacleError(f"obstacle '{spec}' has a value that is not a number") from None
    if len(values) != count or len(vel) != 2:
        raise ObstacleError(f"obstacle '{spec}' must be {form}, optionally @VX,VY")
    if not all(math.isfinite(v) for v in values + vel):
        raise ObstacleError(f"obstacle '{spec}' must have finite values")
    try:
        return cls(*values, vel[0], vel[1], name=name)
    except ObstacleError as exc:
        raise ObstacleError(f"obstacle '{spec}': {exc}") from None


def format_obstacle(obs):
    """The spec :func:`parse_obstacle` reads back (velocity included; a path is not a spec).

    Parameters
    ----------
    obs : Circle or Box
        The obstacle.
    """
    if isinstance(obs, Circle):
        text = f"circle:{obs.x:.17g},{obs.y:.17g},{obs.r:.17g}"
    else:
        text = f"box:{obs.x:.17g},{obs.y:.17g},{obs.w:.17g},{obs.h:.17g},{obs.deg:.17g}"
    return text + (f"@{obs.vx:.17g},{obs.vy:.17g}" if obs.vx or obs.vy else "")


# ----------------------------------------------------------------------- distances
def _point_segment(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    s = 0.0 if L2 == 0.0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / L2))
    return math.hypot(px - ax - s * dx, py - ay - s * dy)


def _rect_point(fp, px, py):
    """Signed distance from the body-frame point to the footprint rectangle."""
    dx = max(fp.x_min - px, 0.0, px - fp.x_max)
    dy = max(fp.y_min - py, 0.0, py - fp.y_max)
    if dx > 0.0 or dy > 0.0:
        return math.hypot(dx, dy)
    return -min(px - fp.x_min, fp.x_max - px, py - fp.y_min, fp.y_max - py)


def polygon_distance(a, b):
    """Signed distance between two convex polygons given by their corners (in order).

    Positive: the smallest distance between them.  Negative: minus the depth of their
    overlap, the smallest translation that separates them (separating-axis theorem: for
    convex polygons it lies along one of the edge normals).

    Parameters
    ----------
    a, b : sequence of (x, y)
        Corners of each polygon, in order around it.
    """
    gap = -math.inf
    for poly in (a, b):
        n = len(poly)
        for k in range(n):
            (x0, y0), (x1, y1) = poly[k], poly[(k + 1) % n]
            nx, ny = y1 - y0, x0 - x1
            L = math.hypot(nx, ny)
            if L == 0.0:
                continue
            nx, ny = nx / L, ny / L
            pa = [nx * x + ny * y for x, y in a]
            pb = [nx * x + ny * y for x, y in b]
            gap = max(gap, min(pb) - max(pa), min(pa) - max(pb))
    if gap <= 0.0:
        return gap
    best = math.inf
    for p, q in ((a, b), (b, a)):
        m = len(q)
        for px, py in p:
            for k in range(m):
                best = min(best, _point_segment(px, py, *q[k], *q[(k + 1) % m]))
    return best


def clearance(pose, obstacle, footprint=DEFAULT_FOOTPRINT, t=0.0):
    """Signed clearance between the footprint at ``pose`` and ``obstacle`` at time ``t``.

    Parameters
    ----------
    pose : tuple
        ``(x, y, theta)`` of the robot's centre of mass [m, m, rad].
    obstacle : Circle or Box
        The obstacle (a moving one where it is at ``t``).
    footprint : Footprint, optional
        The robot's outline (default :data:`DEFAULT_FOOTPRINT`).
    t : float, optional
        Time [s] (for a moving obstacle).

    Returns
    -------
    float
        The distance between them [m] when apart, minus the depth of their overlap when
        they meet (0 touching).
    """
    x, y, th = pose
    if isinstance(obstacle, Circle):
        ox, oy, _ = obstacle.pose(t)
        c, s = math.cos(th), math.sin(th)
        dx, dy = ox - x, oy - y
        return _rect_point(footprint, c * dx + s * dy, -s * dx + c * dy) - obstacle.r
    return polygon_distance(footprint.world_corners(x, y, th), obstacle.corners(t))


def min_clearance(pose, obstacles, footprint=DEFAULT_FOOTPRINT, t=0.0):
    """Smallest :func:`clearance` over ``obstacles`` (``math.inf`` with none).

    Parameters
    ----------
    pose : tuple
        ``(x, y, theta)`` [m, m, rad].
    obstacles : sequence of Circle or Box
        The obstacles.
    footprint : Footprint, optional
        The robot's outline.
    t : float, optional
        Time [s].
    """
    return min((clearance(pose, o, footprint, t) for o in obstacles), default=math.inf)


# ----------------------------------------------------------------------- prediction
def twist_pose(pose, u, omega, dt, alpha=-0.10):
    """Pose after ``dt`` at a constant body twist: speed ``u``, yaw rate ``omega``.

    The centre of mass has the body velocity ``(u, -alpha omega)`` (the axle midpoint
    never moves sideways; the plant's own kinematics), integrated exactly (SE(2)
    exponential).

    Parameters
    ----------
    pose : tuple
        ``(x, y, theta)`` now [m, m, rad].
    u, omega : float
        Forward speed [m/s] and yaw rate [rad/s].
    dt : float
        Time ahead [s].
    alpha : float, optional
        Body x of the braked-wheel axle [m].
    """
    x, y, th = pose
    w = -alpha * omega
    phi = omega * dt
    if abs(phi) < 1e-9:
        sinc, cosc = 1.0, 0.5 * phi
    else:
        sinc, cosc = math.sin(phi) / phi, (1.0 - math.cos(phi)) / phi
    bx = dt * (u * sinc - w * cosc)
    by = dt * (u * cosc + w * sinc)
    c, s = math.cos(th), math.sin(th)
    return x + c * bx - s * by, y + s * bx + c * by, th + phi


def swept_clearance(pose, u, omega, horizon, obstacles, footprint=DEFAULT_FOOTPRINT, t=0.0,
                    spacing=0.01, alpha=-0.10):
    """Smallest clearance of the footprint swept over ``horizon`` at a constant twist.

    The motion is sampled at a time step ``dt`` such that no point of the footprint moves
    by more than ``spacing`` relative to any point of any obstacle between two samples
    (``dt (hypot(u, alpha omega) + |omega| R + v_obs) <= spacing``, ``R`` the footprint's
    radius, ``v_obs`` the fastest obstacle).  The clearance is 1-Lipschitz in such
    displacements, so the true smallest clearance over the horizon is at most
    ``spacing / 2`` below the value returned.

    Parameters
    ----------
    pose : tuple
        ``(x, y, theta)`` now [m, m, rad].
    u, omega : float
        Predicted forward speed [m/s] and yaw rate [rad/s].
    horizon : float
        Time ahead [s].
    obstacles : sequence of Circle or Box
        The obstacles (moving ones move over the horizon).
    footprint : Footprint, optional
        The robot's outline.
    t : float, optional
        Time now [s] (the obstacles' clock).
    spacing : float, optional
        Largest relative displacement between samples [m]; the error bound is half of it.
    alpha : float, optional
        Body x of the braked-wheel axle [m] (see :func:`twist_pose`).

    Returns
    -------
    tuple
        ``(clearance, t_min)``: the smallest sampled clearance [m] and the time ahead at
        which it occurred [s].
    """
    if spacing <= 0.0:
        raise ValueError(f"spacing must be positive (got {spacing!r})")
    v_obs = max((o.speed for o in obstacles), default=0.0)
    rate = math.hypot(u, alpha * omega) + abs(omega) * footprint.radius + v_obs
    n = max(1, math.ceil(horizon * rate / spacing)) if horizon > 0.0 else 0
    best, when = math.inf, 0.0
    for k in range(n + 1):
        dt = horizon * k / n if n else 0.0
        c = min_clearance(twist_pose(pose, u, omega, dt, alpha), obstacles, footprint, t + dt)
        if c < best:
            best, when = c, dt
    return best, when
