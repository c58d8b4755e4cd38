"""The run figures, asserted on their artists (legend labels, lines, patches, colours), not pixels.

The run folders are written here by hand (trajectory.csv, system.json, summary.json as a run
writes them), so each figure's content is known exactly.
"""

import json
import math

import pytest
from matplotlib.colors import to_rgba
from matplotlib.patches import Circle, Polygon, Rectangle

from mamr_cosim.model import Phase
from mamr_cosim.path_plot import FIXED_COLOUR, MOVING_COLOUR, OUTLINES, outline_rows, path_figure
from mamr_cosim.plots import FAULT_STYLE, effort_figure, plot_run_dir, pose_figure
from mamr_cosim.run_view import RunView, recorded_obstacles, spans

CONTROLLER = ("controller.F_d", "controller.brake_1", "controller.brake_2", "controller.phase",
              "controller.theta_d", "controller.parked", "controller.fault", "controller.fault_time")
SCHEDULE = ("controller.F_d", "controller.brake_1", "controller.brake_2", "controller.part",
            "controller.done")


def write_run(folder, phases, columns=CONTROLLER, run=None, plant=None, summary=None, extra=None, step=0.1):
    """A run folder of ``len(phases)`` rows: x = t, y = 0, theta = 0; ``extra`` adds columns."""
    folder.mkdir(parents=True, exist_ok=True)
    extra = extra or {}
    header = ["time", *columns, "plant.x", "plant.y", "plant.theta", *extra]
    lines = [",".join(header)]
    for i, ph in enumerate(phases):
        t = i * step
        ctrl = {"controller.phase": ph, "controller.parked": int(ph == Phase.PARKED)}
        row = [t] + [ctrl.get(c, 0.0) for c in columns] + [t, 0.0, 0.0] + [v[i] for v in extra.values()]
        lines.append(",".join(repr(float(v)) for v in row))
    (folder / "trajectory.csv").write_text("\n".join(lines) + "\n")
    record = {"run": run if run is not None else {"name": folder.name, "start": [0.0, 0.0, 0.0],
                                                  "waypoints": [[2.0, 0.5, 10.0, 0]]},
              "system": {"parameters": {"plant": plant or {}}}}
    (folder / "system.json").write_text(json.dumps(record))
    if summary is not None:
        (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def legend_texts(legend):
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


def figure_legend(fig):
    return [text for legend in fig.legends for text in legend_texts(legend)]


def vlines(ax):
    """(x, colour, linestyle, label) of the axis' vertical lines (axvline)."""
    out = []
    for line in ax.get_lines():
        xs = line.get_xdata()
        if len(xs) == 2 and xs[0] == xs[1] and tuple(line.get_ydata()) == (0, 1):
            out.append((float(xs[0]), line.get_color(), line.get_linestyle(), line.get_label()))
    return out


def shaded_spans(ax):
    """(x0, x1) of the axis' phase shading (axvspan rectangles)."""
    out = []
    for p in ax.patches:
        if isinstance(p, Rectangle):
            out.append((round(p.get_x(), 9), round(p.get_x() + p.get_width(), 9)))
        elif isinstance(p, Polygon):        # axvspan is a Polygon in newer matplotlib
            xs = p.get_xy()[:, 0]
            out.append((round(float(xs.min()), 9), round(float(xs.max()), 9)))
    return sorted(out)


PARK_LAST = [Phase.REACH_S1] * 5 + [Phase.SLIDE_S1] * 5 + [Phase.PARKED]
PARK_SPAN = [Phase.REACH_S1] * 5 + [Phase.SLIDE_S1] * 5 + [Phase.PARKED] * 4


# ---------------------------------------------------------------------------- fault runs
def fault_run(tmp_path):
    return write_run(tmp_path / "exp1", PARK_LAST, plant={"fault": "drive_off", "fault_time": 0.5},
                     summary={"fault": "drive_off", "fault_time": 0.8, "stopped_by": "drive fault"})


def test_a_fault_run_marks_the_fault_onset_and_its_detection_on_every_time_axis(tmp_path):
    view = RunView.load(fault_run(tmp_path))
    assert (view.fault, view.fault_onset) == ("drive_off", 0.5)
    assert (view.detected, view.detection_time) == ("drive_off", 0.8)
    onset, detection = FAULT_STYLE["onset"], FAULT_STYLE["detection"]
    for fig in (pose_figure(view), effort_figure(view)):
        axes = fig.axes
        assert len(axes) == 3
        for ax in axes:
            marks = [(x, c, ls) for x, c, ls, _ in vlines(ax)]
            assert marks == [(0.5, onset["color"], onset["ls"]), (0.8, detection["color"], detection["ls"])]
        labels = legend_texts(axes[0].get_legend())
        assert "fault drive_off at 0.50 s" in labels
        assert "drive_off detected at 0.80 s" in labels


def test_the_detection_comes_from_the_controllers_fault_column_without_a_summary(tmp_path):
    folder = write_run(tmp_path / "exp1", PARK_LAST, plant={"fault": "brake_2_off", "fault_time": 0.3},
                       extra={})
    lines = (folder / "trajectory.csv").read_text().splitlines()
    header = lines[0].split(",")
    i_code, i_time = header.index("controller.fault"), header.index("controller.fault_time")
    rows = [line.split(",") for line in lines[1:]]
    for row in rows[7:]:
        row[i_code], row[i_time] = "2.0", "0.7"
    (folder / "trajectory.csv").write_text("\n".join([lines[0]] + [",".join(r) for r in rows]) + "\n")
    view = RunView.load(folder)
    assert (view.detected, view.detection_time) == ("brake_2_off", 0.7)
    assert [x for x, *_ in vlines(pose_figure(view).axes[1])] == [0.3, 0.7]


def test_a_run_without_a_fault_has_no_fault_marks(tmp_path):
    summary = {"fault": "none", "fault_time": None}
    view = RunView.load(write_run(tmp_path / "exp1", PARK_LAST, summary=summary))
    assert view.fault_onset is None and view.detection_time is None
    for fig in (pose_figure(view), effort_figure(view)):
        assert all(vlines(ax) == [] for ax in fig.axes)
    assert effort_figure(view).axes[0].get_legend() is None


# ---------------------------------------------------------------------------- phases
def test_spans_gives_the_last_rows_phase_no_width():
    t = [0.0, 0.1, 0.2, 0.3]
    assert spans(t, [1, 1, 2, 5]) == [(1, 0.0, 0.2), (2, 0.2, 0.3), (5, 0.3, 0.3)]


def test_parked_is_in_the_legend_only_where_a_parked_span_is_shaded(tmp_path):
    last = RunView.load(write_run(tmp_path / "a", PARK_LAST))
    fig = pose_figure(last)
    assert figure_legend(fig) == ["reach s1", "slide s1"]
    assert shaded_spans(fig.axes[0]) == [(0.0, 0.5), (0.5, 1.0)]
    long = RunView.load(write_run(tmp_path / "b", PARK_SPAN))
    for fig in (pose_figure(long), effort_figure(long)):
        assert figure_legend(fig) == ["reach s1", "slide s1", "parked"]
        assert shaded_spans(fig.axes[0]) == [(0.0, 0.5), (0.5, 1.0), (1.0, 1.3)]


# ---------------------------------------------------------------------------- schedule runs
def identify_run(tmp_path):
    run = {"name": "identify", "start": [0.0, 0.0, 0.0], "waypoints": [[0.0, 0.0, 0.0, 0]]}
    return write_run(tmp_path / "identify", [0] * 12, columns=SCHEDULE, run=run,
                     summary={"stopped_by": "schedule played", "fault": "none", "fault_time": None})


def test_the_identify_runs_figures_have_no_target_no_phases_and_no_parked(tmp_path):
    view = RunView.load(identify_run(tmp_path))
    assert not view.controlled and view.target is None
    pose, effort, path = pose_figure(view), effort_figure(view), path_figure(view)
    for fig in (pose, effort):
        assert fig.legends == []
        assert all(shaded_spans(ax) == [] for ax in fig.axes)
    labels = legend_texts(pose.axes[0].get_legend()) + legend_texts(path.axes[0].get_legend())
    assert "target" not in labels and "parked" not in labels
    assert legend_texts(path.axes[0].get_legend()) == ["CoM path", "footprint", "start"]
    # no horizontal target line on x or y
    assert [line.get_label() for line in pose.axes[0].get_lines()] == ["robot"]


def test_plot_writes_the_identify_runs_figures(tmp_path):
    written = plot_run_dir(identify_run(tmp_path))
    assert [p.name for p in written] == ["pose.png", "effort.png", "path.png"]
    assert all(p.stat().st_size > 10_000 for p in written)


# ---------------------------------------------------------------------------- the floor
def obstacle_run(tmp_path):
    n = len(PARK_SPAN)
    run = {"name": "custom", "start": [0.0, 0.0, 0.0],
           "waypoints": [[0.6, 0.4, 20.0, 1], [1.4, 0.0, 0.0, 1]],
           "obstacles": ["circle:0.7,-0.1,0.2", "box:1.0,0.8,0.4,0.2,30", "circle:1.0,2.0,0.15@0,-1"]}
    mover = {"obstacle.o3.x": [1.0] * n, "obstacle.o3.y": [2.0 - 0.1 * i for i in range(n)],
             "obstacle.o3.theta": [0.0] * n}
    return write_run(tmp_path / "custom", PARK_SPAN, run=run, extra=mover)


def test_the_path_draws_fixed_obstacles_via_points_footprints_and_movers_at_the_outline_times(tmp_path):
    view = RunView.load(obstacle_run(tmp_path))
    ax = path_figure(view).axes[0]
    picks = outline_rows(len(view.data["time"]))
    assert len(picks) == OUTLINES and picks[-1] == len(PARK_SPAN) - 1
    fixed = [p for p in ax.patches if p.get_facecolor() == to_rgba(FIXED_COLOUR, 0.8)]
    assert sorted(type(p).__name__ for p in fixed) == ["Circle", "Polygon"]
    circle = next(p for p in fixed if isinstance(p, Circle))
    assert (tuple(circle.center), circle.radius) == ((0.7, -0.1), 0.2)
    box = next(p for p in fixed if isinstance(p, Polygon))
    assert tuple(box.get_xy()[:4].mean(axis=0)) == (pytest.approx(1.0), pytest.approx(0.8))
    moving = to_rgba(MOVING_COLOUR)[:3]
    movers = [p for p in ax.patches if isinstance(p, Circle) and p.get_edgecolor()[:3] == moving]
    assert len(movers) == len(picks)
    # the mover's recorded centre at each outline row (its obstacle.o3 columns)
    assert [tuple(m.center) for m in movers] == [(1.0, pytest.approx(2.0 - 0.1 * i)) for i in picks]
    footprints = [p for p in ax.patches if isinstance(p, Polygon) and p.get_linestyle() == "--"]
    assert len(footprints) == len(picks)
    first = footprints[0].get_xy()[:4]       # the footprint at the start pose (0, 0, 0)
    assert sorted(map(tuple, first.round(9))) == sorted(view.footprint.corners)
    labels = legend_texts(ax.get_legend())
    assert labels == ["CoM path", "footprint", "fixed obstacle", "moving obstacle", "start", "via point",
                      "target"]
    via = [line for line in ax.get_lines() if line.get_label() == "via point"]
    assert [(float(v.get_xdata()[0]), float(v.get_ydata()[0])) for v in via] == [(0.6, 0.4)]


def test_a_mover_without_recorded_columns_is_drawn_from_its_own_velocity(tmp_path):
    n = len(PARK_SPAN)
    run = {"name": "custom", "start": [0.0, 0.0, 0.0], "waypoints": [[1.4, 0.0, 0.0, 1]],
           "obstacles": ["circle:1.0,2.0,0.15@0,-1"]}
    view = RunView.load(write_run(tmp_path / "custom", PARK_SPAN, run=run))
    ax = path_figure(view).axes[0]
    movers = [p for p in ax.patches if isinstance(p, Circle)]
    picks = outline_rows(n)
    assert [tuple(m.center) for m in movers] == [(1.0, pytest.approx(2.0 - 0.1 * i)) for i in picks]
    assert math.isclose(movers[0].radius, 0.15)


def test_a_movers_recorded_columns_are_found_by_their_order_whatever_its_name(tmp_path):
    n = len(PARK_SPAN)
    run = {"name": "custom", "start": [0.0, 0.0, 0.0], "waypoints": [[1.4, 0.0, 0.0, 1]],
           "obstacles": ["circle:0.7,-0.1,0.2", "circle:1.0,2.0,0.15@0,-1"]}
    cart = {"obstacle.Cart.x": [3.0] * n, "obstacle.Cart.y": [5.0 - 0.2 * i for i in range(n)],
            "obstacle.Cart.theta": [0.0] * n}
    view = RunView.load(write_run(tmp_path / "custom", PARK_SPAN, run=run, extra=cart))
    assert recorded_obstacles(view.data) == ["Cart"]
    assert view.obstacle_pose(1, 3) == (3.0, pytest.approx(4.4), 0.0)      # recorded, not the spec's motion
    assert view.obstacle_pose(0, 3) == (0.7, -0.1, 0.0)                     # fixed: where its spec says
    ax = path_figure(view).axes[0]
    movers = [p for p in ax.patches if isinstance(p, Circle) and p.get_facecolor()[3] == 0.0]
    assert [tuple(m.center) for m in movers] == [(3.0, pytest.approx(5.0 - 0.2 * i)) for i in outline_rows(n)]


def test_a_run_without_obstacles_draws_none(tmp_path):
    ax = path_figure(RunView.load(write_run(tmp_path / "exp1", PARK_SPAN))).axes[0]
    assert not any(isinstance(p, Circle) for p in ax.patches)
    assert "fixed obstacle" not in legend_texts(ax.get_legend())


# ---------------------------------------------------------------------------- comparisons
def test_compare_figure_gives_every_run_its_own_colour_style_and_legend_entry():
    import numpy as np

    from mamr_cosim.plots import compare_figure

    t = np.linspace(0.0, 1.0, 11)
    same = {"time": t, "plant.x": t, "plant.y": 0.0 * t, "plant.theta": 0.0 * t}
    fig = compare_figure({"Kp = 10": same, "Kp = 16": same, "Kp = 24": same}, title="paths")
    path_ax, heading_ax = fig.axes
    for ax in (path_ax, heading_ax):
        assert legend_texts(ax.get_legend()) == ["Kp = 10", "Kp = 16", "Kp = 24"]
        runs = [line for line in ax.get_lines() if not line.get_label().startswith("_")]
        styles = [(line.get_color(), line.get_linestyle(), line.get_linewidth()) for line in runs]
        assert len({s[0] for s in styles}) == len({s[1] for s in styles}) == 3
        assert [s[2] for s in styles] == sorted((s[2] for s in styles), reverse=True)   # wide under narrow
    ends = [line for line in path_ax.get_lines() if line.get_label().startswith("_")]
    assert [(line.get_marker(), line.get_color()) for line in ends] == [("o", "C0"), ("s", "C1"), ("^", "C2")]
    assert [(float(e.get_xdata()[0]), float(e.get_ydata()[0])) for e in ends] == [(1.0, 0.0)] * 3
    [inset] = path_ax.child_axes        # zoomed to the end, the same lines in it
    assert inset.get_xlim() == pytest.approx((0.85, 1.15))
    assert inset.get_ylim() == pytest.approx((-0.15, 0.15))
    assert [(line.get_color(), line.get_linestyle()) for line in inset.get_lines()] == [
        (line.get_color(), line.get_linestyle()) for line in path_ax.get_lines()]
