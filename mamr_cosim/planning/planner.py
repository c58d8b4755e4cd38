"""Via points around fixed obstacles, chosen before the robot moves.

:func:`plan_route` returns the intermediate waypoints (with their forward/backward legs)
the controller takes as ``--via`` so that the swept footprint of every manoeuvre it will
make (predicted by :func:`~mamr_cosim.planning.legs.predict_path`) keeps ``clearance`` from
every obstacle.  When the controller's own path to the target is clear there are none.

The search is a lazy roadmap over the controller's own legs (docs/obstacles.md, "Why not
OMPL's Reeds-Shepp"): candidate via positions in a band along the obstacles, on the start's
and the target's lines and on a coarse grid; Dijkstra over them (length plus a cost per leg);
the node path found is followed leg by leg with the controller's replay
(:func:`~mamr_cosim.planning.legs.predict_leg`, forward or backward, the arrival heading or a
line's heading at each via), every leg's swept footprint checked; a leg that fails every
option removes its edge and the search runs again.  A shortcut pass then drops via points
the remaining ones make unnecessary.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..errors import ConfigError
from ..model.controller import format_waypoints
from ..model.geometry import wrap_angle
from ..model.obstacles import DEFAULT_FOOTPRINT, min_clearance
from ..model.params import ControllerParams
from .legs import Pivot, arrival_heading, predict_leg, predict_path
from .swept import ObstacleField, near_primitives, segments_clearance, sweep_hulls

#: the clearance asked for by default [m] (``--clearance``)
DEFAULT_CLEARANCE = 0.05
# cost of a leg beyond its slides and pivots: halt, "stopped", hold, ramp [s]
_LEG_COST = 1.5
_PIVOT_RATE = 0.6        # mean pivot rate [rad/s]
_BACK_FACTOR = 1.2       # backward slides are slower to settle (docs/controller.md, item 21)
_MIN_LEG = 0.45          # legs at least this long: no approach point (approach_distance 0.4)
_FINE, _COARSE, _BAND = 0.2, 0.5, 0.3      # candidate grids [m] and the fine band's width [m]
_LINE = (0.5, 0.8, 1.2, 1.6, -0.5, -0.8, -1.2)   # candidates on the final line, behind (+) the target
_SLACK = 0.03            # how far a slide may start beside its node line (edge filter) [m]
_LEG_LENGTH = 0.6        # a leg's fixed cost as a length in the node graph [m]
_MAX_ROUNDS = 400        # node paths tried (each failed one removes an edge)
_DOUBT_MARGIN = 0.5      # how far the controller's corrections strayed from the replay (measured 0.40 m)


class PlanningError(ConfigError):
    """No plan: a start or target that meets an obstacle, or no route (one line, exit 2)."""


@dataclass(frozen=True)
class Plan:
    """A route for the controller.

    Parameters
    ----------
    via : tuple
        Intermediate waypoints ``(x, y, theta, direction)`` [m, m, rad, +1/-1], empty when
        the controller's own path is clear.
    waypoints : tuple
        ``via`` followed by the target: what the controller takes (``parse_waypoints`` form).
    primitives : tuple
        The predicted manoeuvres (:class:`~mamr_cosim.planning.legs.Pivot`, ``Slide``).
    clearance : float
        Predicted clearance of the swept footprint, a lower bound within the sampling's
        sagitta [m].
    required : float
        The clearance the plan was made to keep [m] (below ``--clearance`` only when the
        start or the target itself is closer than that to an obstacle).
    planning_time : float
        Wall-clock time of :func:`plan_route` [s].
    cpu_time : float
        Its CPU (process) time [s].
    """

    via: tuple
    waypoints: tuple
    primitives: tuple
    clearance: float
    required: float
    planning_time: float
    cpu_time: float = 0.0

    def waypoint_string(self):
        """The controller's ``waypoints`` parameter (``x,y,deg,dir;...``, target last)."""
        return format_waypoints(self.waypoints)

    def via_options(self):
        """The via points as ``--via`` values: ``x,y,deg,fwd|back``."""
        names = {1: "fwd", -1: "back", 0: ""}
        return [f"{x:.6g},{y:.6g},{math.degrees(t):.6g}" + (f",{names[d]}" if d else "")
                for x, y, t, d in self.via]


def _fmt_pose(pose):
    x, y, th = pose[:3]
    return f"({x:g}, {y:g}, {math.degrees(th):g} deg)"


def _fmt_obstacle(o):
    if hasattr(o, "r"):
        return f"circle:{o.x:g},{o.y:g},{o.r:g}"
    return f"box:{o.x:g},{o.y:g},{o.w:g},{o.h:g},{o.deg:g}"


def _leg_cost(prims, v_max):
    cost = _LEG_COST
    for prim in prims:
        if isinstance(prim, Pivot):
            cost += abs(prim.turn) / _PIVOT_RATE
        else:
            cost += prim.length / v_max
    return cost


class _Search:
    def __init__(self, start, target, obstacles, required, footprint, params, deadline):
        self.start, self.target = start, target
        self.obstacles = list(obstacles)
        self.field = ObstacleField(self.obstacles)
        self.required = required
        self.footprint = footprint
        self.p = params
        self.deadline = deadline
        self.nodes = self._nodes()

    # -- candidate via positions
    def _nodes(self):
        """Candidate via positions: where the footprint fits at any heading with the clearance.

        A fine grid (``_FINE``) in a band along the obstacles (up to ``_BAND`` beyond the
        least free distance: gaps, corridor ends, pocket mouths), a coarse grid (``_COARSE``)
        elsewhere, points on the target's final line, and the target itself, last.
        """
        fp, c = self.footprint, self.required
        self.free = free = c + fp.radius + 0.01
        xf, yf, thf = self.target[:3]
        xs = [self.start[0], xf] + [o.x for o in self.field.obstacles]
        ys = [self.start[1], yf] + [o.y for o in self.field.obstacles]
        lo_x, hi_x, lo_y, hi_y = min(xs) - 1.2, max(xs) + 1.2, min(ys) - 1.2, max(ys) + 1.2

        def grid(step):
            gx, gy = np.meshgrid(np.arange(lo_x, hi_x + 1e-9, step), np.arange(lo_y, hi_y + 1e-9, step))
            return np.column_stack([gx.ravel(), gy.ravel()])

        fine, coarse = grid(_FINE), grid(_COARSE)
        xs0, ys0, ths = self.start
        line = np.array([(xf - d * math.cos(thf), yf - d * math.sin(thf)) for d in _LINE]
                        + [(xs0 + d * math.cos(ths), ys0 + d * math.sin(ths)) for d in _LINE])
        if self.field.obstacles:
            d_fine = shapely.distance(shapely.points(fine), self.field.union)
            d_coarse = shapely.distance(shapely.points(coarse), self.field.union)
            d_line = shapely.distance(shapely.points(line), self.field.union)
            pts = np.concatenate([fine[(d_fine >= free) & (d_fine < free + _BAND)],
                                  coarse[d_coarse >= free + _BAND], line[d_line >= free]])
            n_line = int((d_line >= free).sum())
        else:
            pts, n_line = np.concatenate([coarse, line]), len(line)
        nodes = [(float(q[0]), float(q[1])) for q in pts] + [(xf, yf)]
        n = len(nodes)
        # on the target's final line a via may take the target's heading (then the last leg is
        # a straight slide on S2); on the start's heading line the start's (the first leg is)
        self.fixed = {}
        for k in range(n - 1 - n_line, n - 1):
            for pose in (self.target, self.start):
                x, y = nodes[k]
                c, si = math.cos(pose[2]), math.sin(pose[2])
                if abs(-si * (x - pose[0]) + c * (y - pose[1])) < 1e-9:
                    self.fixed.setdefault(k, []).append(pose[2])
        self.xy = np.asarray(nodes)
        return nodes

    def clear(self, prims):
        return _clear(prims, self.field, self.required, self.footprint)

    def _edges(self):
        """Edges between nodes (start included, last): long enough, their line clear of the obstacles.

        The line of the centre of mass keeps at least ``required`` plus the footprint's
        half width less ``_SLACK`` (the first pivot moves the slide's start off the node).
        """
        xy = np.vstack([self.xy, self.start[:2]])
        n = len(xy)
        i, j = np.triu_indices(n, 1)
        length = np.hypot(*(xy[j] - xy[i]).T)
        ok = np.flatnonzero(length >= _MIN_LEG)
        if self.field.obstacles and len(ok):
            half = min(-self.footprint.y_min, self.footprint.y_max)
            gap = segments_clearance(xy[i[ok]], xy[j[ok]], self.field)
            ok = ok[gap >= max(self.required + half - _SLACK, 0.0)]
        W = np.zeros((n, n))
        W[i[ok], j[ok]] = W[j[ok], i[ok]] = length[ok] + _LEG_LENGTH
        return W

    def _shortest(self, W, src, dst):
        _, pred = dijkstra(csr_matrix(W), directed=False, indices=src, return_predecessors=True)
        if pred[dst] < 0:
            return None
        path = [dst]
        while path[-1] != src:
            path.append(int(pred[path[-1]]))
        return path[::-1]

    def _options(self, pose, k, last):
        """The waypoints a leg from ``pose`` to node ``k`` can take, least pivoting first."""
        x, y = self.nodes[k]
        bearing = math.atan2(y - pose[1], x - pose[0])
        out = []
        for sigma in (1.0, -1.0):
            turn = abs(wrap_angle(bearing + (0.0 if sigma > 0 else math.pi) - pose[2]))
            if last:
                if self.target[3] and sigma != self.target[3]:
                    continue
                turn += abs(wrap_angle(bearing + (0.0 if sigma > 0 else math.pi) - self.target[2]))
                out.append((turn, (x, y, self.target[2], int(sigma))))
                continue
            out.append((turn, (x, y, arrival_heading(pose, (x, y), sigma, self.p), int(sigma))))
            for heading in self.fixed.get(k, ()):
                out.append((turn + 0.5, (x, y, heading, int(sigma))))
        return [wp for _, wp in sorted(out, key=lambda o: o[0])]

    def _leg(self, pose, wp, last):
        first = pose == self.start
        key = (pose, wp, last)
        hit = self._legs.get(key)
        if hit is None:
            doubts = []
            prims = predict_leg(pose, wp, last, self.p, first=first, doubts=doubts)
            hit = (not doubts and self.clear(prims), prims[-1].end if prims else pose)
            self._legs[key] = hit
        return hit

    def _follow(self, path):
        """Waypoints along a node path whose legs all keep the clearance, or the failing edge."""
        T = len(self.nodes) - 1
        worst = [0]

        def dfs(i, pose):
            if time.process_time() > self.deadline:
                return None
            last = path[i + 1] == T
            for wp in self._options(pose, path[i + 1], last):
                ok, end = self._leg(pose, wp, last)
                if not ok:
                    continue
                if last:
                    return [wp]
                rest = dfs(i + 1, end)
                if rest is not None:
                    return [wp] + rest
            worst[0] = max(worst[0], i)
            return None

        route = dfs(0, self.start)
        return route, (path[worst[0]], path[worst[0] + 1])

    def _ends(self, W, src, dst):
        """Keep only the last legs into the target that are clear.

        A last leg is checked from its node at the heading of the bearing to the target (no
        first pivot), the least it can need: a target no last leg reaches is refused at once.
        """
        xf, yf = self.target[:2]
        for k in np.flatnonzero(W[dst]).tolist():
            if k == src:
                continue
            x, y = self.nodes[k]
            bearing = math.atan2(yf - y, xf - x)
            ok = False
            for sigma in (1.0, -1.0):
                pose = (x, y, wrap_angle(bearing + (0.0 if sigma > 0 else math.pi)))
                if self.target[3] and sigma != self.target[3]:
                    continue
                wp = (xf, yf, self.target[2], int(sigma))
                if self._leg(pose, wp, True)[0]:
                    ok = True
                    break
            if not ok:
                W[dst, k] = W[k, dst] = 0.0
            if time.process_time() > self.deadline:
                return

    def run(self):
        """The waypoints of a route (via points and the target), [] when there is none, None on time."""
        self._legs = {}
        W = self._edges()
        src, dst = len(self.nodes), len(self.nodes) - 1
        W[src, dst] = W[dst, src] = 0.0       # the direct leg was checked before
        self._ends(W, src, dst)
        for _ in range(_MAX_ROUNDS):
            if time.process_time() > self.deadline:
                return None
            path = self._shortest(W, src, dst)
            if path is None:
                return []
            route, (a, b) = self._follow(path)
            if route is not None:
                return route
            W[a, b] = W[b, a] = 0.0
        return None


def _clear(prims, field, required, footprint):
    near = near_primitives(prims, field, required, footprint)
    if not near:
        return True
    hulls, sag = sweep_hulls(near, footprint)
    return field.clear(hulls, required + sag)


def _route_ok(start, waypoints, field, required, footprint, params):
    doubts = []
    prims = predict_path(start, waypoints, params, doubts)
    return not doubts and _clear(prims, field, required, footprint), prims


def _time_of(start, waypoints, params):
    return sum(_leg_cost([p], params.v_max) - _LEG_COST for p in predict_path(start, waypoints, params)) \
        + _LEG_COST * len(waypoints)


def _shortcut(start, via, target, field, required, footprint, params):
    """Drop via points whose neighbours make them unnecessary (each removal re-checked whole)."""
    via = list(via)
    k = 0
    while k < len(via):
        trial = via[:k] + via[k + 1:]
        ok, _ = _route_ok(start, trial + [target], field, required, footprint, params)
        if ok and _time_of(start, trial + [target], params) <= _time_of(start, via + [target], params):
            via = trial
        else:
            k += 1
    return via


def plan_route(start, target, obstacles, clearance=DEFAULT_CLEARANCE, footprint=DEFAULT_FOOTPRINT,
               params=None, time_limit=2.0):
    """Via points that keep the controller's swept footprint ``clearance`` from the obstacles.

    Parameters
    ----------
    start : tuple
        ``(x, y, theta)`` [m, m, rad].
    target : tuple
        ``(x, y, theta)`` or ``(x, y, theta, direction)`` [m, m, rad; +1, -1, 0 = auto].
    obstacles : sequence of Circle or Box
        Fixed obstacles (moving ones are taken where they are at time 0).
    clearance : float, optional
        Clearance to keep [m] (default 0.05).
    footprint : Footprint, optional
        The robot's outline.
    params : ControllerParams, optional
        The controller's parameters (its geometry and thresholds decide its manoeuvres).
    time_limit : float, optional
        CPU-time budget of the search [s] (default 2; process time, so that a loaded machine
        does not refuse a route it would find); past it the route counts as not found.

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        One line: the start or the target footprint meets an obstacle, or no route.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    p = params if params is not None else ControllerParams()
    if clearance < 0.0 or not math.isfinite(clearance):
        raise PlanningError(f"clearance must be zero or positive (got {clearance!r})")
    start = tuple(float(v) for v in start[:3])
    target = tuple(float(v) for v in target[:3]) + (int(target[3]) if len(target) > 3 else 0,)
    obstacles = [o.at(0.0) for o in obstacles]
    for what, pose in (("start", start), ("target", target)):
        for o in obstacles:
            if min_clearance(pose[:3], [o], footprint) <= 0.0:
                raise PlanningError(f"the {what} {_fmt_pose(pose)} footprint meets obstacle "
                                    f"{_fmt_obstacle(o)}")
    # a start or target closer than the clearance: keep what they have (less 1 mm) there
    required = min([clearance] + [min_clearance(q[:3], obstacles, footprint) - 1e-3 for q in (start, target)])
    field = ObstacleField(obstacles)
    doubts = []
    prims = predict_path(start, [target], p, doubts)
    # the controller's own path: clear of the obstacles, or where the replay is known to part
    # from the controller (docs/obstacles.md), clear of them by _DOUBT_MARGIN more
    if _clear(prims, field, required + (_DOUBT_MARGIN if doubts else 0.0), footprint):
        return Plan((), (target,), tuple(prims), _clearance(prims, field, footprint), required,
                    time.perf_counter() - t0, time.process_time() - c0)
    search = _Search(start, target, obstacles, required, footprint, p, c0 + time_limit)
    route = search.run()
    if not route:
        why = "within the time limit" if route is None else f"with {required:g} m clearance"
        raise PlanningError(f"no route from {_fmt_pose(start)} to {_fmt_pose(target)} {why} "
                            f"around {len(obstacles)} obstacle(s)")
    via, final = route[:-1], route[-1]
    via = _shortcut(start, via, final, field, required, footprint, p)
    ok, prims = _route_ok(start, via + [final], field, required, footprint, p)
    if not ok:       # the legs were checked one by one from the same poses: cannot happen
        raise PlanningError(f"no route from {_fmt_pose(start)} to {_fmt_pose(target)}: "
                            "the joined legs do not replay as planned")
    return Plan(tuple(via), tuple(via) + (final,), tuple(prims), _clearance(prims, field, footprint),
                required, time.perf_counter() - t0, time.process_time() - c0)


def _clearance(prims, field, footprint):
    hulls, sag = sweep_hulls(prims, footprint)
    return field.clearance(hulls, sag)
