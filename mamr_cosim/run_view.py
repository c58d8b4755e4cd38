"""What a run folder's figures show, read from its record: the path, the task, the floor, the fault.

A :class:`RunView` gathers it from ``trajectory.csv``, ``system.json`` (the run's start,
waypoints and obstacle specs; the units' parameters: geometry and the plant's fault) and
``summary.json`` (the fault the controller concluded and when).  A run without the
controller's ``phase`` column (a command schedule, e.g. ``mamr-cosim identify``) has no
target and no phases: its figures show neither.
"""

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .model.obstacles import DEFAULT_FOOTPRINT, Footprint, parse_obstacle
from .model.params import PLANT

__all__ = ["NO_FAULT", "RunView", "read_trajectory", "recorded_obstacles", "spans"]

#: the plant's ``fault`` when it has none
NO_FAULT = PLANT.fault.default
#: the controller's column of its phase (a schedule run has none)
PHASE_COLUMN = "controller.phase"


def read_trajectory(path):
    """A trajectory.csv as a dict of numpy arrays by column name.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    dict
        Column name -> numpy array.
    """
    import numpy as np

    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[float(v) for v in r] for r in reader if r]
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def spans(t, codes):
    """The runs of equal codes as ``(code, t_begin, t_end)``, ``t_end`` the next run's first time.

    A run of the last row alone has ``t_begin == t_end`` (a span of no width).

    Parameters
    ----------
    t : sequence of float
        Times of the rows.
    codes : sequence of int
        A code per row.

    Returns
    -------
    list of tuple
    """
    out = []
    start = 0
    n = len(t)
    for i in range(1, n + 1):
        if i == n or codes[i] != codes[start]:
            out.append((int(codes[start]), float(t[start]), float(t[min(i, n - 1)])))
            start = i
    return out


def _json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}


def recorded_obstacles(data):
    """Names of the obstacles with pose columns (``obstacle.NAME.x``, ``.y``, ``.theta``), in column order.

    Parameters
    ----------
    data : dict
        The trajectory's columns.

    Returns
    -------
    list of str
    """
    names = []
    for col in data:
        head, _, axis = col.rpartition(".")
        if head.startswith("obstacle.") and axis == "x":
            name = head[len("obstacle."):]
            if all(f"obstacle.{name}.{k}" in data for k in ("y", "theta")):
                names.append(name)
    return names


@dataclass
class RunView:
    """One run folder's record as its figures need it.

    Attributes
    ----------
    data : dict
        ``trajectory.csv``'s columns (numpy arrays).
    start : list or None
        Start pose ``[x, y, deg]``.
    waypoints : list
        ``[x, y, deg]`` per waypoint, the target last; empty for a schedule run.
    obstacles : list
        The floor's obstacles (:class:`~mamr_cosim.model.obstacles.Circle`, ``Box``).
    footprint : Footprint
        The robot's outline.
    alpha, b : float
        Axle position and half track of the braked wheels [m] (the plant's parameters).
    fault : str
        The plant's fault (``"none"``).
    fault_onset : float or None
        When it begins [s] (None without a fault).
    detected : str
        The fault the controller concluded (``"none"``).
    detection_time : float or None
        When it concluded it [s].
    stopped_by : str
        Why the run ended ("" when the record does not say).
    """

    data: dict
    start: list = None
    waypoints: list = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    footprint: Footprint = DEFAULT_FOOTPRINT
    alpha: float = PLANT.alpha.default
    b: float = PLANT.b.default
    fault: str = NO_FAULT
    fault_onset: float = None
    detected: str = NO_FAULT
    detection_time: float = None
    stopped_by: str = ""

    @property
    def controlled(self):
        """True for a run of the parking controller (it has phases and a target)."""
        return PHASE_COLUMN in self.data

    def obstacle_pose(self, index, row):
        """Where obstacle ``index`` of :attr:`obstacles` was at a row.

        A moving obstacle's pose is its recorded columns (the run writes them for the moving
        obstacles in their order, whatever their names); without them, and for a fixed
        obstacle, its own motion from the spec.

        Parameters
        ----------
        index : int
            Position in :attr:`obstacles`.
        row : int
            The trajectory's row.

        Returns
        -------
        tuple
            ``(x, y, theta)`` [m, m, rad].
        """
        obstacle = self.obstacles[index]
        recorded = recorded_obstacles(self.data)
        movers = [k for k, o in enumerate(self.obstacles) if o.moving]
        if obstacle.moving and len(recorded) == len(movers):
            name = recorded[movers.index(index)]
            return tuple(float(self.data[f"obstacle.{name}.{k}"][row]) for k in ("x", "y", "theta"))
        return obstacle.pose(float(self.data["time"][row]))

    @property
    def target(self):
        """The final waypoint ``[x, y, deg]``, None for a schedule run."""
        return self.waypoints[-1] if self.waypoints else None

    @classmethod
    def load(cls, run_dir, csv_path=None):
        """Read a run folder.

        Parameters
        ----------
        run_dir : str or Path
            The folder (``system.json`` and ``summary.json`` are optional).
        csv_path : str or Path, optional
            Its trajectory (default ``run_dir/trajectory.csv``).

        Returns
        -------
        RunView
        """
        run_dir = Path(run_dir)
        data = read_trajectory(csv_path or run_dir / "trajectory.csv")
        record = _json(run_dir / "system.json")
        summary = _json(run_dir / "summary.json")
        run = record.get("run", {}) if isinstance(record.get("run"), dict) else {}
        system = record.get("system", {}) if isinstance(record.get("system"), dict) else {}
        plant = (system.get("parameters") or {}).get("plant") or {}
        view = cls(data=data, start=run.get("start"))
        if view.controlled:
            view.waypoints = [list(w[:3]) for w in run.get("waypoints", [])]
        view.obstacles = [parse_obstacle(s) for s in run.get("obstacles", [])]
        if run.get("footprint"):
            view.footprint = Footprint(*run["footprint"])
        view.alpha = float(plant.get(PLANT.alpha.name, PLANT.alpha.default))
        view.b = float(plant.get(PLANT.b.name, PLANT.b.default))
        view.fault = str(plant.get(PLANT.fault.name, NO_FAULT))
        if view.fault != NO_FAULT:
            view.fault_onset = float(plant.get(PLANT.fault_time.name, PLANT.fault_time.default))
        view._detection(summary)
        view.stopped_by = str(summary.get("stopped_by") or "")
        return view

    def _detection(self, summary):
        """The concluded fault from the summary, else from the controller's ``fault`` column."""
        concluded = summary.get("fault")
        if concluded and concluded != NO_FAULT and summary.get("fault_time") is not None:
            self.detected, self.detection_time = str(concluded), float(summary["fault_time"])
            return
        codes = self.data.get("controller.fault")
        if codes is None:
            return
        from .model.params import FAULTS

        for i, code in enumerate(codes):
            if code and math.isfinite(code):
                self.detected = FAULTS[int(code)] if 0 <= int(code) < len(FAULTS) else str(int(code))
                times = self.data.get("controller.fault_time")
                self.detection_time = float(times[i] if times is not None else self.data["time"][i])
                return
