"""The x-y figure of a run (paper Fig. 13): the path, the robot at its outline times, the floor.

:func:`path_figure` draws the centre-of-mass path; at the outline times (nine rows spread
over the run and its last) the robot's body and wheels and its footprint (the rectangle the
clearance is computed for); the start, the via points (the planner's around fixed
obstacles, and given ones) and the target; the fixed obstacles; and each moving obstacle
where it was at the robot's outline times (its ``obstacle.NAME`` columns), shaded alike.
"""

import math

__all__ = ["FIXED_COLOUR", "MOVING_COLOUR", "OUTLINES", "obstacle_patch", "outline_rows", "path_figure",
           "robot_outline"]

#: rows spread over the run where the robot (and the moving obstacles) are drawn, with the last
OUTLINES = 9
#: face colour of a fixed obstacle
FIXED_COLOUR = "0.55"
#: edge colour of a moving obstacle
MOVING_COLOUR = "C1"


def robot_outline(x, y, theta, alpha=-0.10, b=0.12, length=0.30, width=0.22, wheel=0.06):
    """Body rectangle and wheel segments of the robot at a pose (lists of (xs, ys))."""
    c, s = math.cos(theta), math.sin(theta)

    def world(px, py):
        return x + c * px - s * py, y + s * px + c * py

    front, rear = length / 2 + 0.05, -length / 2 + 0.05
    body = [world(px, py) for px, py in ((rear, -width / 2), (front, -width / 2), (front, width / 2),
                                         (rear, width / 2), (rear, -width / 2))]
    wheels = []
    for py in (b, -b):          # braked wheels at (alpha, +-b), along x_r
        wheels.append([world(alpha - wheel / 2, py), world(alpha + wheel / 2, py)])
    drive = 0.12                # omni drive wheel on the centre line, ahead of the CoM
    wheels.append([world(drive - wheel / 2, 0.0), world(drive + wheel / 2, 0.0)])
    return body, wheels


def outline_rows(n, count=OUTLINES):
    """The rows of ``n`` where outlines are drawn: ``count`` spread evenly, the last included.

    Parameters
    ----------
    n : int
        Number of rows.
    count : int, optional
        How many.

    Returns
    -------
    list of int
    """
    import numpy as np

    return sorted(set(np.linspace(0, n - 1, count).astype(int)) | {n - 1})


def obstacle_patch(obstacle, pose, **style):
    """A patch of an obstacle's shape at a pose.

    Parameters
    ----------
    obstacle : Circle or Box
        Its shape.
    pose : tuple
        ``(x, y, theta)`` of its centre [m, m, rad].
    **style
        Patch properties (colours, alpha, ...).

    Returns
    -------
    matplotlib.patches.Patch
    """
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon

    x, y, th = pose
    if hasattr(obstacle, "r"):
        return CirclePatch((x, y), obstacle.r, **style)
    c, s = math.cos(th), math.sin(th)
    corners = [(x + c * bx - s * by, y + s * bx + c * by)
               for bx, by in ((-obstacle.w / 2, -obstacle.h / 2), (obstacle.w / 2, -obstacle.h / 2),
                              (obstacle.w / 2, obstacle.h / 2), (-obstacle.w / 2, obstacle.h / 2))]
    return Polygon(corners, closed=True, **style)


def _obstacles(ax, view, picks):
    fixed = moving = False
    for k, obs in enumerate(view.obstacles):
        if not obs.moving:
            ax.add_patch(obstacle_patch(obs, obs.pose(0.0), facecolor=FIXED_COLOUR, edgecolor="0.25", lw=0.8,
                                        alpha=0.8, zorder=2, label=None if fixed else "fixed obstacle"))
            fixed = True
            continue
        for j, i in enumerate(picks):
            shade = 0.2 + 0.8 * j / max(1, len(picks) - 1)
            label = "moving obstacle" if not moving and j == len(picks) - 1 else None
            ax.add_patch(obstacle_patch(obs, view.obstacle_pose(k, i), facecolor="none",
                                        edgecolor=MOVING_COLOUR, lw=1.0, alpha=shade, zorder=2, label=label))
        moving = True


def path_figure(view):
    """The x-y path with the robot's outlines and footprints, the task and the obstacles.

    Parameters
    ----------
    view : RunView
        The run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    d = view.data
    fig = Figure(figsize=(6.0, 4.2))
    ax = fig.subplots()
    x, y, th = d["plant.x"], d["plant.y"], d["plant.theta"]
    ax.plot(x, y, color="k", lw=1.0, label="CoM path", zorder=3)
    picks = outline_rows(len(x))
    for j, i in enumerate(picks):
        body, wheels = robot_outline(x[i], y[i], th[i], view.alpha, view.b)
        shade = 0.25 + 0.75 * j / max(1, len(picks) - 1)
        ax.plot(*zip(*body, strict=True), color=(0.2, 0.3, 0.6, shade), lw=0.8)
        for k, w in enumerate(wheels):
            ax.plot(*zip(*w, strict=True), color="C3" if k < 2 else "0.3", lw=2.2, alpha=shade,
                    solid_capstyle="butt")
        ax.add_patch(Polygon(view.footprint.world_corners(x[i], y[i], th[i]), closed=True, facecolor="none",
                             edgecolor="C0", ls="--", lw=0.6, alpha=shade, zorder=2,
                             label="footprint" if j == len(picks) - 1 else None))
    _obstacles(ax, view, picks)
    if view.start is not None:
        ax.plot(view.start[0], view.start[1], "o", color="C2", ms=5, label="start")
    for k, (wx, wy, wd) in enumerate(view.waypoints):
        last = k == len(view.waypoints) - 1
        ax.plot(wx, wy, "*" if last else "s", color="C3" if last else "C1", ms=9 if last else 5,
                label="target" if last else ("via point" if k == 0 else None), zorder=4)
        ax.annotate("", (wx + 0.15 * math.cos(math.radians(wd)), wy + 0.15 * math.sin(math.radians(wd))),
                    (wx, wy), arrowprops={"arrowstyle": "->", "color": "C3" if last else "C1"})
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best")
    return fig
