"""Figure of one optimal benchmark: the three paths with the robot outline, and the schedule."""

import math
from pathlib import Path

#: (result key, legend, colour, line style) of the three paths
PATHS = (("lower_path", "lower bound (relaxed optimum)", "C0", "--"),
         ("schedule_path", "realised schedule (exact plant)", "C3", "-"),
         ("smc_path", "SMC", "k", "-"))


def plot_optimal(result, out_path, target=None):
    """Write the figure of an :func:`~mamr_cosim.optimal.benchmark.optimal_benchmark` result.

    Top: the paths of the lower-bound optimum, the realised schedule (exact plant) and the SMC,
    with the robot's outline at the start, the target and a few poses of each, and the fixed
    obstacles of the result (grey). Bottom: the
    schedule's drive command and brakes against time.

    Parameters
    ----------
    result : dict
        From ``optimal_benchmark``.
    out_path : str or Path
        PNG to write.
    target : tuple, optional
        Target pose (x, y, deg) drawn as an outline (default: the schedule's last pose).

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plots import PAPER_STYLE

    out_path = Path(out_path)
    with plt.rc_context(PAPER_STYLE):
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.0, 7.0), gridspec_kw={"height_ratios": [2.2, 1]})
        _paths(ax, result, target)
        _schedule(ax2, result["schedule_rows"])
        fig.tight_layout()
        fig.savefig(out_path)
        plt.close(fig)
    return out_path


def _paths(ax, result, target):
    """The three paths with outlines along them, the obstacles, the start and the target."""
    import matplotlib.pyplot as plt

    from ..model.params import PLANT
    from ..plots import robot_outline

    p = result.get("plant_params", {})
    alpha, b = (p.get(q.name, q.default) for q in (PLANT.alpha, PLANT.b))

    def outline(x, y, th, colour, lw=0.7):
        body, wheels = robot_outline(x, y, th, alpha, b)
        ax.plot(*zip(*body, strict=True), color=colour, lw=lw)
        for w in wheels:
            ax.plot(*zip(*w, strict=True), color=colour, lw=2 * lw)

    for key, label, colour, ls in PATHS:
        path = result.get(key) or []
        if not path:
            continue
        ax.plot([q[1] for q in path], [q[2] for q in path], color=colour, ls=ls, label=label)
        for q in path[:: max(1, len(path) // 6)]:
            outline(q[1], q[2], q[3], colour, 0.5)
    for spec in result.get("obstacles") or ():     # fixed obstacles, grey
        from ..model.obstacles import Circle, parse_obstacle
        o = parse_obstacle(spec)
        if isinstance(o, Circle):
            ax.add_patch(plt.Circle((o.x, o.y), o.r, color="0.6", alpha=0.6, lw=0))
        else:
            ax.add_patch(plt.Polygon(o.corners(), color="0.6", alpha=0.6, lw=0))
    first = (result.get("schedule_path") or result["lower_path"])[0]
    outline(first[1], first[2], first[3], "0.3", 1.0)
    if target is None:
        tx, ty, tdeg = result["schedule_final_pose"]
    else:
        tx, ty, tdeg = target[:3]
    outline(tx, ty, math.radians(tdeg), "C2", 1.0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    smc = f"{result['T_smc']:.2f} s" if result.get("T_smc") is not None else "did not park"
    ax.set_title(f"T_lower {result['T_lower']:.2f} s, T_schedule {result['T_schedule']:.2f} s, "
                 f"T_SMC {smc}")
    ax.legend(loc="best")


def _schedule(ax2, rows):
    """The schedule's drive command (left axis) and brakes (right axis, offset apart) against time."""
    ts = [r[0] for r in rows]
    ax2.step(ts, [r[1] for r in rows], where="post", color="k", label="F_d [N]")
    ax2.set_ylabel("F_d [N]")
    ax2.set_xlabel("time [s]")
    ax3 = ax2.twinx()
    ax3.step(ts, [r[2] + 0.04 for r in rows], where="post", color="C0", label="brake 1")
    ax3.step(ts, [r[3] - 0.04 for r in rows], where="post", color="C1", label="brake 2")
    ax3.set_yticks([0, 1])
    ax3.set_ylim(-0.2, 1.2)
    ax3.set_ylabel("brake on")
    ax3.legend(loc="upper right")
