"""Warm starts of the minimum-time problem along a polyline (e.g. a detour around obstacles)."""

import math

from .problem import Solution, poses_rad


def polyline_guess(points, start, target, plant_params, n):
    """A :class:`~mamr_cosim.optimal.problem.Solution` along a polyline, for a warm start.

    Position by arc length on a smooth-step time law, the heading blended from the start's
    to the target's, the controls zero.

    Parameters
    ----------
    points : sequence of (x, y)
        The polyline from the start's position to the target's [m].
    start, target : tuple
        Poses (x, y, deg) (the target's heading unwrapped to the start's nearest turn).
    plant_params : PlantParams
    n : int
        Nodes minus one.
    """
    (_, _, ta), (_, _, tb) = poses_rad(start, target)
    seg = [math.hypot(x1 - x0, y1 - y0) for (x0, y0), (x1, y1) in zip(points, points[1:], strict=False)]
    L = sum(seg)
    p = plant_params
    T = 2.0 * math.sqrt(max(L, 0.05) * p.m / p.F_max) + 0.8 * math.sqrt(abs(tb - ta) + 0.05)
    times, states = [], []
    for k in range(n + 1):
        s = k / n
        shape = 3 * s * s - 2 * s ** 3
        vel = 6 * s * (1 - s) / T
        d, j = shape * L, 0
        while j < len(seg) - 1 and d > seg[j]:
            d -= seg[j]
            j += 1
        (x0, y0), (x1, y1) = points[j], points[j + 1]
        a = d / seg[j] if seg[j] > 0 else 0.0
        times.append(s * T)
        states.append([x0 + a * (x1 - x0), y0 + a * (y1 - y0), ta + (tb - ta) * shape, L * vel,
                       (tb - ta) * vel])
    return Solution(T, times, states, [[0.0, 0.0, 0.0]] * n, "relaxed", 0.0)
