"""The swept footprint of the controller's manoeuvres as shapely geometry, and its clearance.

A :class:`~mamr_cosim.planning.legs.Slide` translates the footprint rectangle: its swept
area is exactly the convex hull of the rectangle at both ends.  A
:class:`~mamr_cosim.planning.legs.Pivot` rotates it rigidly about the braked wheel's ground
point: between two headings ``step`` apart each footprint point moves on an arc that lies
within the sagitta ``R (1 - cos(step / 2))`` of its chord (``R`` the farthest corner from the
pivot point), so the hulls of consecutive sampled rectangles, grown by that sagitta, cover
the sweep.  :func:`sweep_hulls` returns those convex pieces with the sagitta bound;
:func:`swept_clearance` the smallest distance from them to the obstacles (exact for
circles, taken as points with a radius, and for boxes) minus the bound, a lower bound of
the true clearance of the swept footprint within that bound.
"""

import math

import numpy as np
import shapely

from ..model.obstacles import DEFAULT_FOOTPRINT, Box, Circle
from .legs import Pivot

#: largest heading step between sampled rectangles of a pivot [deg] (the bound: < 1.5 mm)
PIVOT_STEP_DEG = 10.0


def footprint_polygon(pose, footprint=DEFAULT_FOOTPRINT):
    """The footprint at ``pose`` as a shapely polygon.

    Parameters
    ----------
    pose : tuple
        ``(x, y, theta)`` [m, m, rad].
    footprint : Footprint, optional
        The robot's outline.
    """
    return shapely.Polygon(footprint.world_corners(*pose))


def obstacle_geometry(obstacle, t=0.0, quad_segs=64):
    """A shapely polygon of an obstacle where it is at time ``t`` (circles as polygons).

    Parameters
    ----------
    obstacle : Circle or Box
        The obstacle.
    t : float, optional
        Time [s].
    quad_segs : int, optional
        Segments per quarter circle.
    """
    if isinstance(obstacle, Circle):
        x, y, _ = obstacle.pose(t)
        return shapely.Point(x, y).buffer(obstacle.r, quad_segs=quad_segs)
    return shapely.Polygon(obstacle.corners(t))


def _corners(poses, footprint):
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    body = np.asarray(footprint.corners)
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    x = p[:, 0:1] + c * body[:, 0] - s * body[:, 1]
    y = p[:, 1:2] + s * body[:, 0] + c * body[:, 1]
    return np.stack([x, y], axis=-1)        # (n, 4, 2)


def sweep_hulls(primitives, footprint=DEFAULT_FOOTPRINT, step_deg=PIVOT_STEP_DEG):
    """Convex pieces that cover the footprint swept by the primitives, and their bound.

    Parameters
    ----------
    primitives : sequence of Pivot and Slide
        The manoeuvres.
    footprint : Footprint, optional
        The robot's outline.
    step_deg : float, optional
        Largest heading step between sampled rectangles of a pivot [deg].

    Returns
    -------
    tuple
        ``(hulls, sagitta)``: a numpy array of shapely polygons, and per polygon the largest
        distance [m] by which the swept footprint can reach beyond it (0 for a slide).
    """
    pairs, sags = [], []
    far = footprint.radius
    for prim in primitives:
        if isinstance(prim, Pivot):
            n = max(1, math.ceil(abs(math.degrees(prim.turn)) / step_deg))
            poses = [prim.pose(k / n) for k in range(n + 1)]
            reach = far + math.hypot(prim.alpha, prim.wheel)
            sag = reach * (1.0 - math.cos(0.5 * abs(prim.turn) / n))
        else:
            poses = [prim.pose(0.0), prim.end]
            sag = 0.0
        sags.extend([sag] * (len(poses) - 1))
        corners = _corners(poses, footprint)
        pairs.append(np.concatenate([corners[:-1], corners[1:]], axis=1))   # (n, 8, 2)
    if not pairs:
        return np.empty(0, dtype=object), np.empty(0)
    return shapely.convex_hull(shapely.multipoints(np.concatenate(pairs))), np.asarray(sags)


def swept_geometry(primitives, footprint=DEFAULT_FOOTPRINT, step_deg=PIVOT_STEP_DEG):
    """The footprint swept by the primitives as one shapely geometry (the union of :func:`sweep_hulls`).

    Parameters
    ----------
    primitives : sequence of Pivot and Slide
        The manoeuvres.
    footprint : Footprint, optional
        The robot's outline.
    step_deg : float, optional
        Largest heading step between sampled rectangles of a pivot [deg].
    """
    hulls, _ = sweep_hulls(primitives, footprint, step_deg)
    return shapely.union_all(hulls)


class ObstacleField:
    """Fixed obstacles prepared for fast clearance queries of many convex pieces.

    Parameters
    ----------
    obstacles : sequence of Circle or Box
        The obstacles (moving ones are taken where they are at ``t``).
    t : float, optional
        Time [s].
    """

    def __init__(self, obstacles, t=0.0):
        self.obstacles = [o.at(t) for o in obstacles]
        circles = [o for o in self.obstacles if isinstance(o, Circle)]
        boxes = [o for o in self.obstacles if isinstance(o, Box)]
        self.centres = shapely.points(np.array([(o.x, o.y) for o in circles]).reshape(-1, 2))
        self.radii = np.array([o.r for o in circles])
        self.boxes = np.array([shapely.Polygon(o.corners()) for o in boxes], dtype=object)
        for g in (self.centres, self.boxes):
            shapely.prepare(g)
        self.union = shapely.union_all(
            [obstacle_geometry(o) for o in self.obstacles]) if self.obstacles else shapely.Polygon()

    def clearance(self, geoms, less=0.0):
        """Smallest distance from any of ``geoms`` to any obstacle, each less ``less`` [m].

        Parameters
        ----------
        geoms : array of shapely geometries
            Convex pieces (or any geometry); a piece that overlaps an obstacle gives 0.
        less : float or array, optional
            Subtracted from each piece's distance (its sagitta bound).

        Returns
        -------
        float
            ``inf`` with no pieces or no obstacles.
        """
        geoms = np.asarray(geoms, dtype=object).reshape(-1)
        less = np.broadcast_to(np.asarray(less, dtype=float), geoms.shape)[:, None]
        best = math.inf
        if len(geoms) == 0:
            return best
        if len(self.radii):
            d = shapely.distance(geoms[:, None], self.centres[None, :]) - self.radii[None, :] - less
            best = min(best, float(d.min()))
        if len(self.boxes):
            best = min(best, float((shapely.distance(geoms[:, None], self.boxes[None, :]) - less).min()))
        return best

    def clear(self, geoms, margin):
        """Whether every one of ``geoms`` keeps at least ``margin`` from every obstacle.

        Parameters
        ----------
        geoms : array of shapely geometries
            Convex pieces.
        margin : float or array
            The clearance asked for [m], one for all or one per piece.
        """
        geoms = np.asarray(geoms, dtype=object).reshape(-1)
        if len(geoms) == 0:
            return True
        margin = np.broadcast_to(np.asarray(margin, dtype=float), geoms.shape)[:, None]
        if len(self.radii) and shapely.dwithin(geoms[:, None], self.centres[None, :],
                                               self.radii[None, :] + margin).any():
            return False
        return not (len(self.boxes) and shapely.dwithin(geoms[:, None], self.boxes[None, :], margin).any())


def _segment_point(ax, ay, bx, by, px, py):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    f = 0.0 if L2 == 0.0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / L2))
    return math.hypot(px - ax - f * dx, py - ay - f * dy)


def _segment_box(ax, ay, bx, by, box):
    """Distance from the segment a-b to a box (0 when they meet)."""
    th = math.radians(box.deg)
    c, s = math.cos(th), math.sin(th)
    hw, hh = 0.5 * box.w, 0.5 * box.h
    # the segment in the box's frame
    ux, uy = c * (ax - box.x) + s * (ay - box.y), -s * (ax - box.x) + c * (ay - box.y)
    vx, vy = c * (bx - box.x) + s * (by - box.y), -s * (bx - box.x) + c * (by - box.y)
    # Liang-Barsky: does the segment enter the box?
    t0, t1 = 0.0, 1.0
    dx, dy = vx - ux, vy - uy
    inside = True
    for p_, q_ in ((-dx, ux + hw), (dx, hw - ux), (-dy, uy + hh), (dy, hh - uy)):
        if p_ == 0.0:
            if q_ < 0.0:
                inside = False
                break
        else:
            r = q_ / p_
            if p_ < 0.0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
            if t0 > t1:
                inside = False
                break
    if inside:
        return 0.0
    best = min(math.hypot(max(abs(qx) - hw, 0.0), max(abs(qy) - hh, 0.0)) for qx, qy in ((ux, uy), (vx, vy)))
    for cx, cy in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh)):
        best = min(best, _segment_point(ux, uy, vx, vy, cx, cy))
    return best


def _bounds(prim, footprint, step_deg=PIVOT_STEP_DEG):
    """A segment of the centre of rotation (or of the CoM) and a radius that covers the primitive's sweep.

    For a pivot the radius has the sagitta of :func:`sweep_hulls` added, so that a primitive
    this filter passes also passes the hull check (the hulls lie inside the disc).
    """
    if isinstance(prim, Pivot):
        px, py = prim.centre
        reach = max(math.hypot(cx - prim.alpha, cy - prim.wheel) for cx, cy in footprint.corners)
        n = max(1, math.ceil(abs(math.degrees(prim.turn)) / step_deg))
        far = footprint.radius + math.hypot(prim.alpha, prim.wheel)
        sag = far * (1.0 - math.cos(0.5 * abs(prim.turn) / n))
        return px, py, px, py, reach + sag
    return prim.x, prim.y, prim.x1, prim.y1, footprint.radius


def near_primitives(primitives, field, margin, footprint=DEFAULT_FOOTPRINT):
    """The primitives whose sweep may come within ``margin`` of an obstacle (a cheap, safe filter).

    Each primitive's sweep lies within a radius of a segment (a pivot: the farthest corner
    from the braked wheel about its ground point; a slide: the footprint's radius about the
    CoM's segment); a primitive whose segment is farther than that radius plus ``margin``
    from every obstacle is clear, the others need :func:`sweep_hulls`.  (A pivot's radius
    includes the sagitta bound of :func:`sweep_hulls`: what this filter passes, the hull check
    passes too, so a leg checked with the filter and a whole route checked without it agree.)

    Parameters
    ----------
    primitives : sequence of Pivot and Slide
        The manoeuvres.
    field : ObstacleField
        The obstacles.
    margin : float
        The clearance asked for [m].
    footprint : Footprint, optional
        The robot's outline.
    """
    out = []
    for prim in primitives:
        ax, ay, bx, by, radius = _bounds(prim, footprint)
        need = radius + margin
        for o in field.obstacles:
            if isinstance(o, Circle):
                near = _segment_point(ax, ay, bx, by, o.x, o.y) - o.r < need
            else:
                near = _segment_box(ax, ay, bx, by, o) < need
            if near:
                out.append(prim)
                break
    return out


def segments_clearance(a, b, field):
    """Distance from each segment ``a[k]``-``b[k]`` to the nearest obstacle (0 where they meet).

    Vectorised and exact: a circle is its centre's distance to the segment less the radius; a
    box is 0 when the segment meets it (separating axes: the box's two and the segment's
    normal), otherwise the least of the end points' distances to the box and the box corners'
    distances to the segment.

    Parameters
    ----------
    a, b : array of shape (n, 2)
        The segments' end points [m].
    field : ObstacleField
        The obstacles.

    Returns
    -------
    numpy.ndarray
        ``n`` distances [m] (``inf`` with no obstacles).
    """
    a, b = np.asarray(a, dtype=float).reshape(-1, 2), np.asarray(b, dtype=float).reshape(-1, 2)
    d = b - a
    L2 = np.maximum((d * d).sum(axis=1), 1e-300)
    best = np.full(len(a), np.inf)

    def to_segment(p):          # distance of the point p (2,) to every segment
        f = np.clip(((p - a) * d).sum(axis=1) / L2, 0.0, 1.0)
        return np.hypot(*(a + f[:, None] * d - p).T)

    for o in field.obstacles:
        if isinstance(o, Circle):
            best = np.minimum(best, to_segment(np.array([o.x, o.y])) - o.r)
            continue
        th = math.radians(o.deg)
        c, si = math.cos(th), math.sin(th)
        hw, hh = 0.5 * o.w, 0.5 * o.h
        rot = np.array([[c, -si], [si, c]])
        ua, ub = (a - (o.x, o.y)) @ rot, (b - (o.x, o.y)) @ rot        # in the box's frame
        hit = (np.minimum(ua[:, 0], ub[:, 0]) <= hw) & (np.maximum(ua[:, 0], ub[:, 0]) >= -hw) \
            & (np.minimum(ua[:, 1], ub[:, 1]) <= hh) & (np.maximum(ua[:, 1], ub[:, 1]) >= -hh)
        nx, ny = -(ub[:, 1] - ua[:, 1]), ub[:, 0] - ua[:, 0]
        off = nx * ua[:, 0] + ny * ua[:, 1]
        reach = np.abs(nx) * hw + np.abs(ny) * hh
        hit &= np.abs(off) <= reach
        dist = np.minimum(*(np.hypot(np.maximum(np.abs(u[:, 0]) - hw, 0.0),
                                     np.maximum(np.abs(u[:, 1]) - hh, 0.0)) for u in (ua, ub)))
        for corner in np.array(o.corners()):
            dist = np.minimum(dist, to_segment(corner))
        best = np.minimum(best, np.where(hit, 0.0, dist))
    return best


def swept_clearance(primitives, field, footprint=DEFAULT_FOOTPRINT, step_deg=PIVOT_STEP_DEG):
    """A lower bound of the clearance of the footprint swept by the primitives [m].

    The smallest distance from :func:`sweep_hulls` to the obstacles minus the sagitta bound:
    the true clearance is at least this, and at most this plus the bound.

    Parameters
    ----------
    primitives : sequence of Pivot and Slide
        The manoeuvres.
    field : ObstacleField
        The obstacles.
    footprint : Footprint, optional
        The robot's outline.
    step_deg : float, optional
        Largest heading step between sampled rectangles of a pivot [deg].
    """
    hulls, sag = sweep_hulls(primitives, footprint, step_deg)
    return field.clearance(hulls, sag)
