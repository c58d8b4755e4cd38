"""Figures of a run, in the style of the paper's Figs. 9-14 (computation lives elsewhere)."""

import csv
import json
import math
from pathlib import Path

from .model import Phase

_PHASE_COLOURS = {
    Phase.REACH_S1: "#dbe9f6", Phase.SLIDE_S1: "#fde5c8", Phase.REACH_S2: "#d9f0d3",
    Phase.STOP_S2: "#ead7f0", Phase.PARKED: "#eeeeee",
}
PAPER_STYLE = {
    "font.family": "serif", "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9,
    "legend.fontsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8, "axes.grid": True,
    "grid.alpha": 0.3, "lines.linewidth": 1.2, "savefig.dpi": 200, "savefig.bbox": "tight",
}


def read_trajectory(path):
    """A trajectory.csv as a dict of numpy arrays by column name."""
    import numpy as np

    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[float(v) for v in r] for r in reader if r]
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def _target(run_dir):
    try:
        info = json.loads((run_dir / "system.json").read_text())["run"]
        return info["start"], [w[:3] for w in info["waypoints"]]
    except (OSError, KeyError, ValueError):
        return None, []


def _geometry(run_dir):
    """The run's axle position and half track (plant parameters in system.json, else defaults)."""
    from .model.params import PLANT

    params = {}
    try:
        params = json.loads((run_dir / "system.json").read_text())["system"]["parameters"].get("plant", {})
    except (OSError, KeyError, ValueError, TypeError):
        pass
    return tuple(float(params.get(p.name, p.default)) for p in (PLANT.alpha, PLANT.b))


def _shade_phases(ax, t, phase):
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or phase[i] != phase[start]:
            colour = _PHASE_COLOURS.get(int(phase[start]))
            if colour:
                ax.axvspan(t[start], t[min(i, len(t) - 1)], color=colour, lw=0, zorder=0)
            start = i


def _phase_legend(ax, phases):
    from matplotlib.patches import Patch

    handles = [Patch(color=_PHASE_COLOURS[p], label=p.name.replace("_", " ").lower())
               for p in Phase if p in _PHASE_COLOURS and p in phases]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 1.32), ncol=len(handles),
              frameon=False, handlelength=1.2)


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


def plot_run(csv_path, out_dir=None):
    """Write pose.png, effort.png and path.png for one trajectory.csv; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    csv_path = Path(csv_path)
    run_dir = csv_path.parent
    out_dir = Path(out_dir) if out_dir else run_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    d = read_trajectory(csv_path)
    if len(d["time"]) < 2:
        raise ValueError(f"{csv_path} holds fewer than two samples")
    t = d["time"]
    phase = d["controller.phase"].astype(int)
    start, waypoints = _target(run_dir)
    present = {Phase(int(p)) for p in np.unique(phase)}
    written = []
    with plt.rc_context(PAPER_STYLE):
        # x, y, theta with the sliding-surface angle (paper Figs. 10, 12)
        fig, axes = plt.subplots(3, 1, figsize=(6.0, 5.6), sharex=True)
        for ax, key, label in ((axes[0], "plant.x", "x [m]"), (axes[1], "plant.y", "y [m]")):
            _shade_phases(ax, t, phase)
            ax.plot(t, d[key], color="k", label="robot")
            if waypoints:
                i = 0 if key.endswith("x") else 1
                ax.axhline(waypoints[-1][i], color="C3", ls="--", lw=0.9, label="target")
            ax.set_ylabel(label)
        _shade_phases(axes[2], t, phase)
        axes[2].plot(t, np.degrees(d["plant.theta"]), color="k", label=r"$\theta$")
        if "controller.theta_d" in d:
            active = phase != int(Phase.INIT)
            axes[2].plot(t[active], np.degrees(d["controller.theta_d"][active]), color="C0", ls="--",
                         label=r"sliding-surface angle $\theta_d$")
        axes[2].set_ylabel(r"$\theta$ [deg]")
        axes[2].set_xlabel("time [s]")
        axes[2].legend(loc="best")
        axes[0].legend(loc="lower right")
        _phase_legend(axes[0], present)
        fig.align_ylabels(axes)
        written.append(out_dir / "pose.png")
        fig.savefig(written[-1])
        plt.close(fig)

        # driving force and brake states (paper Fig. 9)
        fig, axes = plt.subplots(3, 1, figsize=(6.0, 4.6), sharex=True,
                                 gridspec_kw={"height_ratios": [2.2, 1, 1]})
        _shade_phases(axes[0], t, phase)
        axes[0].step(t, d["controller.F_d"], where="pre", color="k")
        axes[0].set_ylabel(r"$F_d$ [N]")
        _phase_legend(axes[0], present)
        for ax, key, label in ((axes[1], "controller.brake_1", "Brake 1\n(left)"),
                               (axes[2], "controller.brake_2", "Brake 2\n(right)")):
            ax.step(t, d[key], where="pre", color="C3" if key.endswith("1") else "C0")
            ax.set_yticks([0, 1], ["off", "on"])
            ax.set_ylim(-0.2, 1.2)
            ax.set_ylabel(label)
        axes[2].set_xlabel("time [s]")
        fig.align_ylabels(axes)
        written.append(out_dir / "effort.png")
        fig.savefig(written[-1])
        plt.close(fig)

        # x-y path with robot outlines and wheels (paper Fig. 13)
        fig, ax = plt.subplots(figsize=(6.0, 4.2))
        x, y, th = d["plant.x"], d["plant.y"], d["plant.theta"]
        ax.plot(x, y, color="k", lw=1.0, label="CoM path", zorder=3)
        n = len(t)
        picks = sorted(set(np.linspace(0, n - 1, 9).astype(int)) | {n - 1})
        alpha, half_track = _geometry(run_dir)
        for j, i in enumerate(picks):
            body, wheels = robot_outline(x[i], y[i], th[i], alpha, half_track)
            shade = 0.25 + 0.75 * j / max(1, len(picks) - 1)
            ax.plot(*zip(*body, strict=True), color=(0.2, 0.3, 0.6, shade), lw=0.8)
            for k, w in enumerate(wheels):
                ax.plot(*zip(*w, strict=True), color="C3" if k < 2 else "0.3", lw=2.2, alpha=shade,
                        solid_capstyle="butt")
        if start is not None:
            ax.plot(start[0], start[1], "o", color="C2", ms=5, label="start")
        for k, (wx, wy, wd) in enumerate(waypoints):
            last = k == len(waypoints) - 1
            ax.plot(wx, wy, "*" if last else "s", color="C3" if last else "C1", ms=9 if last else 5,
                    label="target" if last else ("via" if k == 0 else None), zorder=4)
            ax.annotate("", (wx + 0.15 * math.cos(math.radians(wd)), wy + 0.15 * math.sin(math.radians(wd))),
                        (wx, wy), arrowprops={"arrowstyle": "->", "color": "C3" if last else "C1"})
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(loc="best")
        written.append(out_dir / "path.png")
        fig.savefig(written[-1])
        plt.close(fig)
    return written


def plot_overlay(run_dirs, out_path):
    """Heading of several runs in one figure (paper Figs. 11 and 12b)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    with plt.rc_context(PAPER_STYLE):
        fig, ax = plt.subplots(figsize=(6.0, 3.0))
        for k, rd in enumerate(run_dirs):
            d = read_trajectory(rd / "trajectory.csv")
            ax.plot(d["time"], np.degrees(d["plant.theta"]), color=f"C{k}", label=rd.name)
            _, wps = _target(rd)
            if wps:
                ax.axhline(wps[-1][2], color=f"C{k}", ls=":", lw=0.8)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(r"$\theta$ [deg]")
        ax.legend(loc="best")
        fig.savefig(out_path)
        plt.close(fig)
    return out_path


def plot_run_dir(run_dir, out_dir=None):
    """Plot a run folder (with trajectory.csv) or every run in a scenario folder."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run folder not found: {run_dir}")
    if (run_dir / "trajectory.csv").is_file():
        return plot_run(run_dir / "trajectory.csv", out_dir)
    runs = sorted(p.parent for p in run_dir.glob("*/trajectory.csv"))
    if not runs:
        raise FileNotFoundError(f"no trajectory.csv in {run_dir} or its subfolders")
    written = []
    for rd in runs:
        written += plot_run(rd / "trajectory.csv", (Path(out_dir) / rd.name) if out_dir else None)
    if len(runs) > 1:
        target = Path(out_dir) if out_dir else run_dir
        target.mkdir(parents=True, exist_ok=True)
        written.append(plot_overlay(runs, target / "heading_overlay.png"))
    return written
