"""The Python API for master scripts: FMUs, systems, runs and their results.

Everything here is re-exported by :mod:`mamr_cosim`.  Like the command line, it is a
thin layer over the parking layer (:mod:`mamr_cosim.parking`: roles, unit specs, one
manoeuvre, one outcome, the run function).  A system is a
:class:`~mamr_cosim.parking.system.SystemDescription`
(which unit fills the plant and the controller slot, how they are connected,
their parameters, the communication step and the coupling); a run is a
:class:`~mamr_cosim.parking.manoeuvre.Manoeuvre` (start pose and waypoints).
"""

from dataclasses import dataclass, field
from pathlib import Path

from .errors import ConfigError
from .fmu.build import default_fmu_dir  # noqa: F401 - public: where the FMUs go without a folder
from .parking.manoeuvre import Manoeuvre
from .parking.run import execute
from .parking.scenarios import SCENARIOS, Scenario, get_scenario
from .parking.system import SystemDescription, default_units
from .record import CsvWriter


def fmu_paths(fmu_dir=None):
    """Where the loop's two FMUs (plant and controller) are, or would be, in a folder.

    Parameters
    ----------
    fmu_dir : str or Path, optional
        Folder of the built FMUs (default :func:`default_fmu_dir`, the per-user cache).

    Returns
    -------
    dict
        ``{"plant": Path, "controller": Path}``; the files need not exist.
    """
    return default_units(fmu_dir)


def build_fmus(fmu_dir=None):
    """Build every FMU from the model code now, and check them with fmpy's validator.

    Parameters
    ----------
    fmu_dir : str or Path, optional
        Folder to write ``MamrPlant.fmu``, ``SmcController.fmu`` and ``MocapSensor.fmu``
        into (created if missing; default :func:`default_fmu_dir`, the per-user cache).

    Returns
    -------
    dict
        ``{"plant": Path, "controller": Path}`` of the built FMUs.
    """
    from .fmu.build import build_all

    build_all(fmu_dir)
    return fmu_paths(fmu_dir)


def ensure_fmus(fmu_dir=None):
    """Locate the FMUs, building them first when missing or older than the model code.

    Parameters
    ----------
    fmu_dir : str or Path, optional
        Folder of the built FMUs (default :func:`default_fmu_dir`, the per-user cache).

    Returns
    -------
    dict
        ``{"plant": Path, "controller": Path}`` of FMUs that exist and are up to date.
    """
    from .fmu.build import ensure_fmus as _ensure

    _ensure(fmu_dir)
    return fmu_paths(fmu_dir)


def default_system(fmu_dir=None, build=True, **fields):
    """The paper's closed loop: MamrPlant.fmu and SmcController.fmu from ``fmu_dir``.

    Parameters
    ----------
    fmu_dir : str or Path, optional
        Folder of the built FMUs (default :func:`default_fmu_dir`, the per-user cache).
    build : bool, optional
        Build the FMUs first when they are missing or stale (default True).
    **fields
        Any other :class:`SystemDescription` field, e.g. ``step=0.005``,
        ``coupling="jacobi"``, ``controller_parameters={"Kp": 20.0}``.

    Returns
    -------
    SystemDescription
    """
    paths = ensure_fmus(fmu_dir) if build else fmu_paths(fmu_dir)
    return SystemDescription(units=paths).replace(**fields)


def with_changes(system, plant_parameters=None, controller_parameters=None, **fields):
    """A copy of ``system`` with parameters added and other fields replaced.

    Parameters
    ----------
    system : SystemDescription
        The system to start from; it is not modified.
    plant_parameters, controller_parameters : dict, optional
        FMU parameters to set on top of those ``system`` already sets (a value
        given here wins), e.g. ``controller_parameters={"Kp": 20.0}``.
    **fields
        Fields to replace, e.g. ``plant=my_unit`` to swap the plant for another
        FMU path, ``"model"`` or any :class:`~mamr_cosim.cosim.units.Unit` object (such
        as the serial hardware adapter), ``units={"sensor": path}`` to add or replace
        units, ``parameters={"sensor": {...}}`` to add parameters of any unit, or
        ``step=0.02``, ``coupling="jacobi"``.

    Returns
    -------
    SystemDescription
    """
    parameters = {n: dict(p) for n, p in system.parameters.items()}
    for role, values in (("plant", plant_parameters), ("controller", controller_parameters),
                         *fields.pop("parameters", {}).items()):
        if values:
            parameters[role] = {**parameters.get(role, {}), **values}
    units = dict(system.units)
    for role in ("plant", "controller"):
        if role in fields:
            units[role] = fields.pop(role)
    for name, spec in fields.pop("units", {}).items():
        units[name] = spec
    order = fields.pop("order", system.order if set(units) == set(system.units) else None)
    return system.replace(units=units, parameters=parameters, order=order, **fields)


def with_params(system, params, sensor=None):
    """``system`` with a parameter set on top; a ``sensor`` section puts the sensor in the loop.

    Parameters
    ----------
    system : SystemDescription
        The system to start from; it is not modified.
    params : str, Path or dict
        A parameter file (TOML, sections ``[plant]``, ``[controller]``, ``[sensor]``; see
        ``params/rig.toml``) or the same as ``{unit: {name: value}}``.
    sensor : str, Path or Unit, optional
        What builds the sensor when ``params`` has a ``sensor`` section (default: the
        ``MocapSensor.fmu`` beside the system's plant FMU, else the in-process model).

    Returns
    -------
    SystemDescription
    """
    from .params_file import load_params
    from .parking.system import with_sensor

    if isinstance(params, (str, Path)):
        values = load_params(params)
    else:
        values = {n: dict(p) for n, p in params.items()}
    sensed = values.pop("sensor", None)
    out = with_changes(system, parameters=values)
    if sensed is not None and "sensor" not in out.units:
        if sensor is None:
            plant = out.units.get("plant")
            beside = Path(str(plant)).with_name("MocapSensor.fmu") if str(plant).endswith(".fmu") else None
            sensor = beside if beside is not None and beside.is_file() else "model"
        out = with_sensor(out, sensor, sensed)
    elif sensed is not None:
        out = with_changes(out, parameters={"sensor": sensed})
    return out


def manoeuvre(start, *waypoints, name="custom", obstacles=(), clearance=0.05, controller_parameters=None):
    """A parking manoeuvre from a start pose through waypoints (planned around obstacles when given).

    Parameters
    ----------
    start : sequence of float
        Start pose ``(x, y, deg)`` in metres and degrees.
    *waypoints : sequence
        Target poses ``(x, y, deg)`` or ``(x, y, deg, direction)`` with direction
        +1 (forward), -1 (backward) or 0 (the controller chooses); the last one is
        where the robot parks.
    name : str, optional
        Name of the run (its output folder).
    obstacles : sequence of str, Circle or Box, optional
        Obstacles (specs ``circle:X,Y,R[@VX,VY]``, ``box:X,Y,W,H,DEG[@VX,VY]`` or objects):
        the via points around the fixed ones are planned now
        (:func:`~mamr_cosim.planning.route.plan_manoeuvre`; give the target only), and the
        run watches its clearance from all of them.
    clearance : float, optional
        Clearance the plan keeps from the fixed obstacles [m].
    controller_parameters : dict, optional
        The controller's parameters the run will use (they decide its manoeuvres).

    Returns
    -------
    Manoeuvre
        :meth:`Manoeuvre.of <mamr_cosim.parking.manoeuvre.Manoeuvre.of>`, with the planned via
        points and the obstacles when there are obstacles.

    Raises
    ------
    ConfigError
        A :class:`~mamr_cosim.planning.planner.PlanningError` (no route, a start or target
        meeting an obstacle) or a spec that does not parse.
    """
    run = Manoeuvre.of(start, *waypoints, name=name)
    if not obstacles:
        return run
    from .planning.route import plan_manoeuvre

    return plan_manoeuvre(run, obstacles, clearance, controller_parameters)[0]


def scenario_runs(scenario):
    """The runs a scenario stands for.

    Parameters
    ----------
    scenario : str, Scenario, Manoeuvre or iterable of Manoeuvre
        A name from :data:`SCENARIOS` (``"exp1"`` ... ``"exp5"``), a scenario,
        one run, or several runs.

    Returns
    -------
    tuple of Manoeuvre
    """
    if isinstance(scenario, str):
        return tuple(get_scenario(scenario).runs)
    if isinstance(scenario, Scenario):
        return tuple(scenario.runs)
    if isinstance(scenario, Manoeuvre):
        return (scenario,)
    runs = tuple(scenario)
    if not runs or not all(isinstance(r, Manoeuvre) for r in runs):
        raise ConfigError("scenario must be a name, a Scenario, or Manoeuvre objects "
                          f"(known names: {', '.join(SCENARIOS)})")
    return runs


@dataclass
class Simulation:
    """One co-simulated run: what was asked, what came out, where it was written.

    Parameters
    ----------
    run : Manoeuvre
        The manoeuvre.
    system : SystemDescription
        The system it ran on.
    summary : dict
        Final pose, position and heading error, time to park, phases, brake
        switches, unit metadata (see :meth:`mamr_cosim.parking.outcome.Outcome.as_summary`).
    result : RunResult
        The record: one row per communication point.
    out_dir : Path or None
        Folder holding ``trajectory.csv``, ``system.json`` and ``summary.json``.
    """

    run: Manoeuvre
    system: SystemDescription
    summary: dict
    result: object
    out_dir: Path = None
    _arrays: dict = field(default=None, repr=False)

    @property
    def columns(self):
        """Recorded column names: ``time`` then ``unit.variable``."""
        return list(self.result.columns)

    @property
    def csv_path(self):
        """The ``trajectory.csv`` written as the run went (None without ``out_dir``)."""
        return self.result.csv_path

    def as_arrays(self):
        """Every recorded column as a numpy array, by name (``"time"``, ``"plant.x"``, ...)."""
        if self._arrays is None:
            self._arrays = self.result.as_arrays()
        return self._arrays

    def column(self, name):
        """One recorded column as a numpy array.

        Parameters
        ----------
        name : str
            ``"time"`` or ``"unit.variable"``, e.g. ``"plant.theta"`` (radians).
        """
        try:
            return self.as_arrays()[name]
        except KeyError:
            raise ConfigError(f"no recorded column '{name}'; recorded: {', '.join(self.columns)}") from None

    def to_csv(self, path, columns=None, every=1):
        """Write the record (or some of its columns, or every n-th row) to a CSV file.

        Parameters
        ----------
        path : str or Path
            File to write.
        columns : list of str, optional
            Columns to keep (default: all); ``time`` is always written first.
        every : int, optional
            Keep every ``every``-th row; the last row is always kept.

        Returns
        -------
        Path
        """
        return write_csv(path, self.result.columns, self.result.rows, columns, every)


def write_csv(path, columns, rows, keep=None, every=1):
    """Write rows to a CSV file with a header, as the recorder does.

    Parameters
    ----------
    path : str or Path
        File to write (its folder is created).
    columns : list of str
        Names of the row entries.
    rows : list of sequence
        The rows.
    keep : list of str, optional
        Columns to write (default: all); ``time``, when it is a column, is always written first.
    every : int, optional
        Keep every ``every``-th row; the last row is always kept.

    Returns
    -------
    Path
    """
    columns = list(columns)
    keep = list(columns if keep is None else keep)
    if "time" in columns:
        keep = ["time"] + [c for c in keep if c != "time"]
    missing = [c for c in keep if c not in columns]
    if missing:
        raise ConfigError(f"no recorded column named {', '.join(missing)}")
    if not (isinstance(every, int) and every >= 1):
        raise ConfigError(f"every must be a positive integer (got {every!r})")
    idx = [columns.index(c) for c in keep]
    picked = list(range(0, len(rows), every))
    if rows and picked[-1] != len(rows) - 1:
        picked.append(len(rows) - 1)
    path = Path(path)
    with CsvWriter(path, keep, flush_rows=len(picked) + 1) as w:
        for k in picked:
            w.write([rows[k][i] for i in idx])
    return path


def read_trajectory(path):
    """Read a ``trajectory.csv`` (or any CSV this package wrote) as numpy arrays.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    dict
        Column name -> 1-D numpy array.
    """
    from .plots import read_trajectory as _read

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"no such CSV file: {path}")
    return _read(path)


def iter_simulate(scenario="exp1", system=None, out_dir=None, progress=False):
    """Co-simulate runs one after another, yielding each as it finishes.

    Parameters
    ----------
    scenario : str, Scenario, Manoeuvre or iterable of Manoeuvre, optional
        What to run (default ``"exp1"``, the paper's first experiment).
    system : SystemDescription, optional
        The closed loop (default: :func:`default_system`, which builds the FMUs
        into ``build/fmus`` when needed).
    out_dir : str or Path, optional
        When given, each run writes ``out_dir/<run name>/trajectory.csv`` (as it
        goes), ``system.json`` and ``summary.json``.
    progress : bool, optional
        Show a progress bar on stderr for runs longer than half a second.

    Yields
    ------
    Simulation
    """
    runs = scenario_runs(scenario)
    system = system if system is not None else default_system()
    if not isinstance(system, SystemDescription):
        raise ConfigError(f"system must be a SystemDescription (got {type(system).__name__})")
    root = Path(out_dir) if out_dir is not None else None
    for run in runs:
        run_dir = root / run.name if root is not None else None
        outcome, result = execute(run, system, run_dir, progress=progress)
        yield Simulation(run, system, outcome.as_summary(), result, run_dir)


def simulate(scenario="exp1", system=None, out_dir=None, progress=False):
    """Co-simulate a scenario's runs through the system's units.

    Parameters
    ----------
    scenario : str, Scenario, Manoeuvre or iterable of Manoeuvre, optional
        What to run (default ``"exp1"``, the paper's first experiment).
    system : SystemDescription, optional
        The closed loop (default: :func:`default_system`).
    out_dir : str or Path, optional
        When given, each run writes ``out_dir/<run name>/trajectory.csv``,
        ``system.json`` and ``summary.json``.
    progress : bool, optional
        Show a progress bar on stderr for runs longer than half a second.

    Returns
    -------
    list of Simulation
        One per run, in order.
    """
    return list(iter_simulate(scenario, system, out_dir, progress))


def plot(source, out_dir=None):
    """Write the paper-style figures (path, pose, drive effort) of a run as PNG files.

    Parameters
    ----------
    source : Simulation, str or Path
        A run that wrote its record (``out_dir`` was given), a ``trajectory.csv``,
        a run folder or a scenario folder of runs.
    out_dir : str or Path, optional
        Where to write the PNGs (default: next to each ``trajectory.csv``).

    Returns
    -------
    list of Path
        The files written.
    """
    from .plots import plot_run, plot_run_dir

    if isinstance(source, Simulation):
        if source.csv_path is None:
            raise ConfigError("this run wrote no trajectory.csv; simulate it with out_dir=... to plot it")
        return plot_run(source.csv_path, out_dir)
    path = Path(source)
    if path.is_file():
        return plot_run(path, out_dir)
    if not path.is_dir():
        raise ConfigError(f"nothing to plot at {path} (give a trajectory.csv or a run folder)")
    return plot_run_dir(path, out_dir)
