"""Figures of a run, in the style of the paper's Figs. 9-14 (computation lives elsewhere).

Each figure is built as a :class:`matplotlib.figure.Figure` from a
:class:`~mamr_cosim.run_view.RunView` (:func:`pose_figure`, :func:`effort_figure`,
:func:`~mamr_cosim.path_plot.path_figure`) and :func:`plot_run` writes them.  The time plots
shade the controller's phases (a phase is in the legend only where its span is shaded) and
mark a fault run's fault onset (the plant's ``fault_time``) and its detection (when the
controller concluded it, from the run record); a schedule run (``identify``) has no target
and no phases.
"""

from pathlib import Path

from .model import Phase
from .path_plot import path_figure, robot_outline
from .run_view import RunView, read_trajectory, spans

__all__ = ["COMPARE_MARKERS", "COMPARE_STYLES", "FAULT_STYLE", "FIGURES", "PAPER_STYLE", "compare_figure",
           "effort_figure", "plot_overlay", "plot_run", "plot_run_dir", "pose_figure", "read_trajectory",
           "robot_outline"]

_PHASE_COLOURS = {
    Phase.REACH_S1: "#dbe9f6", Phase.SLIDE_S1: "#fde5c8", Phase.REACH_S2: "#d9f0d3",
    Phase.STOP_S2: "#ead7f0", Phase.PARKED: "#eeeeee",
}
PAPER_STYLE = {
    "font.family": "serif", "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9,
    "legend.fontsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8, "axes.grid": True,
    "grid.alpha": 0.3, "lines.linewidth": 1.2, "savefig.dpi": 200, "savefig.bbox": "tight",
}
#: line styles of the fault marks on the time plots: its onset and its detection
FAULT_STYLE = {"onset": {"color": "C3", "ls": "-.", "lw": 1.1},
               "detection": {"color": "C4", "ls": ":", "lw": 1.4}}


def _shade_phases(ax, view):
    """Shade the phases' spans of positive width; return the phases shaded."""
    if not view.controlled:
        return set()
    shaded = set()
    for code, t0, t1 in spans(view.data["time"], view.data["controller.phase"].astype(int)):
        colour = _PHASE_COLOURS.get(code)
        if colour and t1 > t0:
            ax.axvspan(t0, t1, color=colour, lw=0, zorder=0)
            shaded.add(Phase(code))
    return shaded


def _phase_legend(fig, shaded):
    from matplotlib.patches import Patch

    handles = [Patch(color=_PHASE_COLOURS[p], label=p.name.replace("_", " ").lower())
               for p in Phase if p in _PHASE_COLOURS and p in shaded]
    if handles:
        fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.885), ncol=len(handles),
                   frameon=False, handlelength=1.2)


def _fault_marks(axes, view):
    """Vertical lines at the fault's onset and at its detection on every time axis."""
    marks = []
    if view.fault_onset is not None:
        marks.append((view.fault_onset, f"fault {view.fault} at {view.fault_onset:.2f} s",
                      FAULT_STYLE["onset"]))
    if view.detection_time is not None:
        marks.append((view.detection_time, f"{view.detected} detected at {view.detection_time:.2f} s",
                      FAULT_STYLE["detection"]))
    for ax in axes:
        for t, label, style in marks:
            ax.axvline(t, label=label if ax is axes[0] else None, zorder=4, **style)
    return bool(marks)


def _figure(**kwargs):
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def pose_figure(view):
    """x, y and theta over time with the sliding-surface angle (paper Figs. 10, 12).

    Parameters
    ----------
    view : RunView
        The run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import numpy as np

    d = view.data
    t = d["time"]
    fig = _figure(figsize=(6.0, 5.6))
    axes = fig.subplots(3, 1, sharex=True)
    shaded = set()
    target = view.target
    for i, (ax, key, label) in enumerate(((axes[0], "plant.x", "x [m]"), (axes[1], "plant.y", "y [m]"))):
        shaded |= _shade_phases(ax, view)
        ax.plot(t, d[key], color="k", label="robot")
        if target is not None:
            ax.axhline(target[i], color="C3", ls="--", lw=0.9, label="target")
        ax.set_ylabel(label)
    shaded |= _shade_phases(axes[2], view)
    axes[2].plot(t, np.degrees(d["plant.theta"]), color="k", label=r"$\theta$")
    if view.controlled and "controller.theta_d" in d:
        active = d["controller.phase"].astype(int) != int(Phase.INIT)
        axes[2].plot(t[active], np.degrees(d["controller.theta_d"][active]), color="C0", ls="--",
                     label=r"sliding-surface angle $\theta_d$")
    axes[2].set_ylabel(r"$\theta$ [deg]")
    axes[2].set_xlabel("time [s]")
    _fault_marks(axes, view)
    axes[2].legend(loc="best")
    axes[0].legend(loc="best")
    _phase_legend(fig, shaded)
    fig.align_ylabels(axes)
    return fig


def effort_figure(view):
    """Driving force and brake states over time (paper Fig. 9).

    Parameters
    ----------
    view : RunView
        The run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    d = view.data
    t = d["time"]
    fig = _figure(figsize=(6.0, 4.6))
    axes = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [2.2, 1, 1]})
    shaded = _shade_phases(axes[0], view)
    axes[0].step(t, d["controller.F_d"], where="pre", color="k")
    axes[0].set_ylabel(r"$F_d$ [N]")
    for ax, key, label in ((axes[1], "controller.brake_1", "Brake 1\n(left)"),
                           (axes[2], "controller.brake_2", "Brake 2\n(right)")):
        ax.step(t, d[key], where="pre", color="C3" if key.endswith("1") else "C0")
        ax.set_yticks([0, 1], ["off", "on"])
        ax.set_ylim(-0.2, 1.2)
        ax.set_ylabel(label)
    if _fault_marks(axes, view):
        axes[0].legend(loc="best")
    _phase_legend(fig, shaded)
    axes[2].set_xlabel("time [s]")
    fig.align_ylabels(axes)
    return fig


#: the (line style, width) of each run of :func:`compare_figure` in turn, with its colour ``C<k>``:
#: wide solid under narrower dashed and dotted lines, so paths that lie on each other still show
COMPARE_STYLES = (("-", 3.0), ("--", 2.0), (":", 1.6), ("-.", 1.3), ((0, (5, 1, 1, 1)), 1.1))
#: end markers of the runs of :func:`compare_figure` in turn
COMPARE_MARKERS = ("o", "s", "^", "D", "v")


#: half width of the inset of :func:`compare_figure` around the first run's end point [m]
ZOOM = 0.15


def _end_zoom(ax, runs):
    """An inset of the paths within :data:`ZOOM` of the first run's end, where they part."""
    first = next(iter(runs.values()))
    xe, ye = first["plant.x"][-1], first["plant.y"][-1]
    inset = ax.inset_axes([0.55, 0.45, 0.42, 0.42])
    for line in ax.get_lines():
        inset.plot(line.get_xdata(), line.get_ydata(), color=line.get_color(), ls=line.get_linestyle(),
                   lw=line.get_linewidth(), marker=line.get_marker(), mfc="none", mew=1.4, ms=6)
    inset.set(xlim=(xe - ZOOM, xe + ZOOM), ylim=(ye - ZOOM, ye + ZOOM), aspect="equal")
    inset.set_title("near the end", fontsize=7)
    inset.tick_params(labelsize=6)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")
    return inset


def compare_figure(runs, title=""):
    """Paths and headings of several runs, each with its own colour, line style and end marker.

    Parameters
    ----------
    runs : dict
        Legend label -> the run's columns (``plant.x``, ``plant.y``, ``plant.theta``, ``time``).
    title : str, optional
        Title of the path panel.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes: the x-y paths (end points marked, an inset zoomed to within :data:`ZOOM`
        of the first run's end) and the heading over time, each with a legend naming every run.
    """
    import numpy as np

    fig = _figure(figsize=(9, 3.4), layout="constrained")
    path_ax, heading_ax = fig.subplots(1, 2)
    for k, (label, d) in enumerate(runs.items()):
        ls, lw = COMPARE_STYLES[k % len(COMPARE_STYLES)]
        style = {"color": f"C{k}", "ls": ls, "lw": lw, "label": label}
        path_ax.plot(d["plant.x"], d["plant.y"], **style)
        path_ax.plot(d["plant.x"][-1], d["plant.y"][-1], COMPARE_MARKERS[k % len(COMPARE_MARKERS)],
                     color=f"C{k}", ms=6, mfc="none", mew=1.4)
        heading_ax.plot(d["time"], np.degrees(d["plant.theta"]), **style)
    _end_zoom(path_ax, runs)
    path_ax.set(xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
    heading_ax.set(xlabel="t [s]", ylabel="theta [deg]", title="heading")
    for ax in (path_ax, heading_ax):
        ax.grid(alpha=0.3)
        ax.legend(loc="lower left" if ax is path_ax else "best")
    return fig


#: the files :func:`plot_run` writes and what draws each
FIGURES = (("pose.png", pose_figure), ("effort.png", effort_figure), ("path.png", path_figure))


def plot_run(csv_path, out_dir=None):
    """Write pose.png, effort.png and path.png for one trajectory.csv; return their paths.

    Parameters
    ----------
    csv_path : str or Path
        The run's ``trajectory.csv`` (its folder's ``system.json`` and ``summary.json`` say
        the task, the obstacles and the fault).
    out_dir : str or Path, optional
        Where to write (default: the CSV's folder).

    Returns
    -------
    list of Path
    """
    import matplotlib

    csv_path = Path(csv_path)
    out_dir = Path(out_dir) if out_dir else csv_path.parent
    view = RunView.load(csv_path.parent, csv_path)
    if len(view.data["time"]) < 2:
        raise ValueError(f"{csv_path} holds fewer than two samples")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with matplotlib.rc_context(PAPER_STYLE):
        for name, build in FIGURES:
            written.append(out_dir / name)
            build(view).savefig(written[-1])
    return written


def plot_overlay(run_dirs, out_path):
    """Heading of several runs in one figure (paper Figs. 11 and 12b)."""
    import matplotlib
    import numpy as np

    with matplotlib.rc_context(PAPER_STYLE):
        fig = _figure(figsize=(6.0, 3.0))
        ax = fig.subplots()
        for k, rd in enumerate(run_dirs):
            view = RunView.load(rd)
            ax.plot(view.data["time"], np.degrees(view.data["plant.theta"]), color=f"C{k}", label=rd.name)
            if view.target is not None:
                ax.axhline(view.target[2], color=f"C{k}", ls=":", lw=0.8)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(r"$\theta$ [deg]")
        ax.legend(loc="best")
        fig.savefig(out_path)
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
