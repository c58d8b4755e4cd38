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
        ``(hulls, sagitta)``: a numpy array of shapely polygons, and the largest distance
        [m] by which the swept footprint can reach beyond them (0 without pivots).
    """
    pairs, sag = [], 0.0
    far = footprint.radius
    for prim in primitives:
        if isinstance(prim, Pivot):
            n = max(1, math.ceil(abs(math.degrees(prim.turn)) / step_deg))
            poses = [prim.pose(k / n) for k in range(n + 1)]
            reach = far + math.hypot(prim.alpha, prim.wheel)
            sag = max(sag, reach * (1.0 - math.cos(0.5 * abs(prim.turn) / n)))
        else:
            poses = [prim.pose(0.0), prim.end]
        corners = _corners(poses, footprint)
        pairs.append(np.concatenate([corners[:-1], corners[1:]], axis=1))   # (n, 8, 2)
    if not pairs:
        return np.empty(0, dtype=object), 0.0
    return shapely.convex_hull(shapely.multipoints(np.concatenate(pairs))), sag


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

    def clearance(self, geoms):
        """Smallest distance from any of ``geoms`` to any obstacle [m] (``inf`` with none).

        Parameters
        ----------
        geoms : array of shapely geometries
            Convex pieces (or any geometry); a piece that overlaps an obstacle gives 0.
        """
        geoms = np.asarray(geoms, dtype=object).reshape(-1)
        best = math.inf
        if len(geoms) == 0:
            return best
        if len(self.radii):
            d = shapely.distance(geoms[:, None], self.centres[None, :]) - self.radii[None, :]
            best = min(best, float(d.min()))
        if len(self.boxes):
            best = min(best, float(shapely.distance(geoms[:, None], self.boxes[None, :]).min()))
        return best

    def clear(self, geoms, margin):
        """Whether every one of ``geoms`` keeps at least ``margin`` from every obstacle.

        Parameters
        ----------
        geoms : array of shapely geometries
            Convex pieces.
        margin : float
            The clearance asked for [m].
        """
        geoms = np.asarray(geoms, dtype=object).reshape(-1)
        if len(geoms) == 0:
            return True
        if len(self.radii) and shapely.dwithin(geoms[:, None], self.centres[None, :],
                                               (self.radii + margin)[None, :]).any():
            return False
        return not (len(self.boxes) and shapely.dwithin(geoms[:, None], self.boxes[None, :], margin).any())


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
    return field.clearance(hulls) - sag
