"""Fixed obstacles as path constraints of the minimum-time problem (docs/optimal.md, "Obstacles").

At every shooting node the robot's footprint (:class:`~mamr_cosim.model.obstacles.Footprint`,
a rectangle in the body frame) must keep out of every obstacle, in a smooth form:

- sample points on the footprint's outline (its corners and points on its edges at most
  :data:`SPACING` apart) must lie outside each obstacle: outside a circle as
  ``|p - c|^2 >= R^2``; outside a box as ``smax(z) >= margin`` with ``z`` the signed
  distances of the point beyond the box's four face lines and ``smax`` the log-sum-exp
  ``(1/k) log sum exp(k z)`` (k = :data:`SHARPNESS`), a smooth upper bound of the max
  within ``log(4) / k``;
- a circle's centre and a box's corners must lie outside the footprint (the same
  log-sum-exp in the body frame): an obstacle cannot sit inside the outline between the
  sample points.

The **relaxed** problem (the lower bound) takes every condition in its *necessary* form:
a footprint that meets no obstacle has each of its points outside it (``R = r``, margin 0)
and ``smax >= max >= 0``; so every collision-free pose is feasible.  The **realisable**
problem takes the *sufficient* form with the clearance ``c``: ``R^2 = (r + c)^2 + s^2 / 4``
(the chord between two samples ``s`` apart keeps ``r + c`` from the centre), a box margin
``c + s / 2 + log(4) / k`` (so the max itself, the distance beyond one face, is at least
``c + s / 2``, and every outline point is within ``s / 2`` of a sample).  The constraints
hold at the nodes; the realised schedule's clearance is measured on the exact plant at
every step (:func:`path_clearance`).

CasADi is imported only when a problem is built.
"""

import math

from ..errors import OptimalError
from ..model.obstacles import DEFAULT_FOOTPRINT, Box, Circle, min_clearance

#: largest distance between two sample points on the footprint's outline [m]
SPACING = 0.05
#: sharpness k of the log-sum-exp max of a box's face distances [1/m]
SHARPNESS = 50.0


def outline_points(footprint=DEFAULT_FOOTPRINT, spacing=SPACING):
    """Body-frame points on the footprint's outline: the corners and edge points ``spacing`` apart at most.

    Parameters
    ----------
    footprint : Footprint
    spacing : float
        Largest gap between neighbours along the outline [m].

    Returns
    -------
    list of tuple
        ``(x, y)`` [m], counter-clockwise from the rear right corner.
    """
    corners = footprint.corners
    out = []
    for k in range(4):
        (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
        n = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / spacing - 1e-9))
        out += [(x0 + (x1 - x0) * j / n, y0 + (y1 - y0) * j / n) for j in range(n)]
    return out


def check_fixed(obstacles):
    """The obstacles, all fixed, as a tuple; :class:`OptimalError` for a moving one (one line)."""
    obstacles = tuple(obstacles or ())
    for o in obstacles:
        if not isinstance(o, (Circle, Box)):
            raise OptimalError(f"optimal: an obstacle must be a Circle or a Box (got {o!r})")
        if o.moving:
            raise OptimalError(f"optimal: obstacle {o.name or o} moves; the optimal-control problem "
                               "takes fixed obstacles only")
    return obstacles


def _smax(cs, zs):
    m = zs[0]
    for z in zs[1:]:
        m = cs.fmax(m, z)
    return m + cs.log(sum(cs.exp(SHARPNESS * (z - m)) for z in zs)) / SHARPNESS


def margins(x, y, th, obstacles, footprint, variant, clearance):
    """The constraint functions of the poses: each must be ``>= 0`` (CasADi or numbers).

    Parameters
    ----------
    x, y, th : casadi.MX or casadi.DM
        Rows of the poses' x, y [m] and heading [rad] (one column per node).
    obstacles : sequence of Circle or Box
        Fixed obstacles.
    footprint : Footprint
    variant : str
        ``relaxed`` (necessary conditions: no clearance) or ``realisable`` (sufficient, with
        ``clearance``).
    clearance : float or casadi.MX
        Clearance of the realisable problem [m].

    Returns
    -------
    list
        Expressions (rows like ``x``), each ``>= 0`` exactly when its condition holds.
    """
    import casadi as cs

    c, s = cs.cos(th), cs.sin(th)
    pts = outline_points(footprint)
    real = variant == "realisable"
    cl = clearance if real else 0.0
    lse = math.log(4.0) / SHARPNESS if real else 0.0
    fp = footprint
    out = []
    for o in obstacles:
        if isinstance(o, Circle):
            R2 = (o.r + cl) ** 2 + (SPACING ** 2 / 4.0 if real else 0.0)
            for bx, by in pts:
                px, py = x + c * bx - s * by, y + s * bx + c * by
                out.append((px - o.x) ** 2 + (py - o.y) ** 2 - R2)
            inside = [(o.x, o.y, lse)]
        else:
            a = math.radians(o.deg)
            ca, sa = math.cos(a), math.sin(a)
            hw, hh = 0.5 * o.w, 0.5 * o.h
            for bx, by in pts:
                dx, dy = x + c * bx - s * by - o.x, y + s * bx + c * by - o.y
                qx, qy = ca * dx + sa * dy, -sa * dx + ca * dy
                margin = cl + (0.5 * SPACING if real else 0.0) + lse
                out.append(_smax(cs, [qx - hw, -qx - hw, qy - hh, -qy - hh]) - margin)
            inside = [(ox, oy, cl + lse) for ox, oy in o.corners()]
        for ox, oy, margin in inside:       # the centre / the box's corners outside the footprint
            dx, dy = ox - x, oy - y
            qx, qy = c * dx + s * dy, -s * dx + c * dy
            out.append(_smax(cs, [qx - fp.x_max, fp.x_min - qx, qy - fp.y_max, fp.y_min - qy]) - margin)
    return out


def add_constraints(opti, poses, obstacles, footprint, variant, clearance):
    """Add :func:`margins` ``>= 0`` at every column of ``poses`` to ``opti``.

    Parameters
    ----------
    opti : casadi.Opti
    poses : casadi.MX
        ``3 x K`` rows x, y, theta of the nodes.
    obstacles, footprint, variant
        As :func:`margins`.
    clearance : float or casadi.MX
        Clearance of the realisable problem [m] (a parameter of the NLP: a re-plan near an
        obstacle keeps what it has).
    """
    for g in margins(poses[0, :], poses[1, :], poses[2, :], obstacles, footprint, variant, clearance):
        opti.subject_to(g >= 0)


def detours(start, target, obstacles, footprint=DEFAULT_FOOTPRINT, clearance=0.0):
    """Initial guesses around the obstacles: polylines passing each obstacle on the left or the right.

    For each side, every obstacle that comes within its extent plus the footprint's radius
    (and ``clearance``) of the straight start-target segment adds a point beside it on that
    side, at its projection on the segment.

    Parameters
    ----------
    start, target : tuple
        Poses ``(x, y, ...)`` [m].
    obstacles : sequence of Circle or Box
    footprint : Footprint
    clearance : float
        Extra distance [m].

    Returns
    -------
    list of list
        Zero, one or two polylines of ``(x, y)`` (none when the segment passes clear).
    """
    (xa, ya), (xb, yb) = start[:2], target[:2]
    L = math.hypot(xb - xa, yb - ya)
    if L < 1e-9:
        return []
    ex, ey = (xb - xa) / L, (yb - ya) / L
    near = []
    for o in obstacles:
        extent = o.r if isinstance(o, Circle) else 0.5 * math.hypot(o.w, o.h)
        need = extent + footprint.radius + clearance + 0.05
        along = (o.x - xa) * ex + (o.y - ya) * ey
        lat = -(o.x - xa) * ey + (o.y - ya) * ex
        if -need < along < L + need and abs(lat) < need:
            near.append((min(max(along, 0.1 * L), 0.9 * L), lat, need))
    if not near:
        return []
    out = []
    for side in (1.0, -1.0):
        pts = [(xa, ya)]
        for along, lat, need in sorted(near):
            off = lat + side * need
            pts.append((xa + along * ex - off * ey, ya + along * ey + off * ex))
        out.append(pts + [(xb, yb)])
    return out


def path_clearance(path, obstacles, footprint=DEFAULT_FOOTPRINT):
    """Smallest exact clearance along a path of ``(t, x, y, theta)`` rows [m] (``inf`` with no obstacles)."""
    return min((min_clearance(tuple(q[1:4]), obstacles, footprint) for q in path), default=math.inf)
