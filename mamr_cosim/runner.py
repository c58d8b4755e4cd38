"""The one run function: a manoeuvre on a system, its record and its summary.

Every run goes through :func:`run_scenario`: the command line, the Python API,
``verify``, the SSP run, the sweep worker and HIL runs (the serial adapter is a unit
of the system).  It writes ``trajectory.csv`` (as the run goes), ``system.json`` and
``summary.json`` into the run folder, which no other run may write at the same time.
"""

import json
import math
import os
import time
from pathlib import Path

from .cosim.execution import CsvRecorder, Execution, Observer, ProgressBar
from .errors import ConfigError
from .model import STOP_REASONS, Phase, wrap_angle
from .model.controller import DRIVE_FAULT_STOP
from .model.params import FAULTS
from .system import SystemDescription

#: communication steps [s] and plant substeps [s] the controller is tuned for
TUNED_STEP = (0.005, 0.05)
TUNED_SUBSTEP_MAX = 0.002


def tuning_warnings(system):
    """Lines warning about a step or substep outside what the controller is tuned for.

    Parameters
    ----------
    system : SystemDescription
        The system to run.

    Returns
    -------
    list of str
    """
    lines = []
    lo, hi = TUNED_STEP
    if not lo <= system.step <= hi:
        lines.append(f"communication step {system.step:g} s is outside {lo:g}-{hi:g} s, the range the "
                     "controller is tuned for; it may not park")
    substep = system.plant_parameters.get("substep")
    if isinstance(substep, (int, float)) and substep > TUNED_SUBSTEP_MAX:
        lines.append(f"plant substep {substep:g} s is above {TUNED_SUBSTEP_MAX:g} s; friction and pivots "
                     "are resolved coarsely")
    return lines


def stop_label(reason):
    """The run's ``stopped_by`` for the controller's ``stop_reason`` (nonzero).

    ``"drive fault"`` for :data:`~mamr_cosim.model.controller.DRIVE_FAULT_STOP`, else
    ``"controller: <reason>"`` (:data:`~mamr_cosim.model.controller.STOP_REASONS`).
    """
    reason = int(reason)
    if reason == DRIVE_FAULT_STOP:
        return STOP_REASONS[DRIVE_FAULT_STOP]
    return f"controller: {STOP_REASONS.get(reason, reason)}"


class ControllerStop(Observer):
    """Ends the run once the controller has given up, the robot at rest on both brakes.

    The controller reports its ``stop_reason`` (a drive fault, a drive too weak for the
    friction, a pivot wheel that cannot hold, no progress) only once the robot is at rest;
    the run's ``stopped_by`` is then :func:`stop_label` of it.  Runs without a
    ``stop_reason`` output are not affected.
    """

    def started(self, execution):
        """Find the controller's ``stop_reason`` column.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        col = "controller.stop_reason"
        self._i = execution.columns.index(col) - 1 if col in execution.columns else None

    def stepped(self, execution):
        """:func:`stop_label` of the ``stop_reason`` once the controller reports one.

        Parameters
        ----------
        execution : Execution
            The running execution.
        """
        if self._i is not None and execution.values[self._i]:
            return stop_label(execution.values[self._i])
        return None


class RunFolderLock:
    """Holds ``RUN_DIR/.lock`` (an advisory lock) while a run writes the folder.

    Parameters
    ----------
    run_dir : Path
        The run folder (created).

    Raises
    ------
    ConfigError
        When another run holds the folder.
    """

    def __init__(self, run_dir):
        self.path = Path(run_dir) / ".lock"
        self._fd = None

    def __enter__(self):
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ConfigError(f"run folder {self.path.parent} is being written by another run; "
                              "wait for it or give another --out") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def __exit__(self, *exc):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
            self.path.unlink(missing_ok=True)


_LAST_RUN_DIR = [None]


def last_run_dir():
    """The run folder of the newest run of this process that had one (None before any)."""
    return _LAST_RUN_DIR[0]


def run_parameters(run, system):
    """Parameters of every unit for one ScenarioRun (radians for angles).

    Parameters
    ----------
    run : ScenarioRun
        Gives the plant's start pose (``x0``, ``y0``, ``theta0``) and the controller's
        ``waypoints``.
    system : SystemDescription
        Its ``parameters`` are set on top (and win over the run's for the same name).

    Returns
    -------
    dict
        Unit name -> {parameter: value}.
    """
    x0, y0, deg0 = run.start
    params = {n: {} for n in system.units}
    params["plant"] = {"x0": x0, "y0": y0, "theta0": math.radians(deg0)}
    params["controller"] = {"waypoints": run.waypoint_string()}
    for n, values in system.parameters.items():
        params.setdefault(n, {}).update(values)
    return params


def build_execution(system):
    """An :class:`~mamr_cosim.cosim.execution.Execution` over the system's units.

    Parameters
    ----------
    system : SystemDescription
        Units, connections, order, step and coupling.

    Returns
    -------
    Execution
    """
    return Execution(system.build_units(), system.connections, system.order, system.step, system.coupling)


def run_scenario(run, system=None, out_dir=None, progress=False, execution=None, observers=()):
    """Co-simulate one :class:`~mamr_cosim.scenarios.ScenarioRun` on a system: the one run function.

    Parameters
    ----------
    run : ScenarioRun
        Start pose and waypoints.
    system : SystemDescription, optional
        The closed loop (default: the FMUs in ``build/fmus``).
    out_dir : str or Path, optional
        Run folder: ``trajectory.csv`` (written as the run goes), ``system.json``,
        ``summary.json`` (also after a failure), and what units keep there (a HIL frame log).
    progress : bool, optional
        Show a progress bar on stderr.
    execution : Execution, optional
        An execution of ``system`` to reuse (its units are reset, not loaded again, and
        stay started for the next run; the caller stops it).  Default: a new one, stopped
        at the end.
    observers : sequence of Observer, optional
        More observers of the run (after the recorders and the progress bar).

    Returns
    -------
    tuple
        ``(summary, result)``: the :func:`summarize` dict and the
        :class:`~mamr_cosim.cosim.execution.RunResult`.
    """
    system = system or SystemDescription()
    out = Path(out_dir) if out_dir is not None else None
    if out is None:
        return _run(run, system, None, progress, execution, observers)
    with RunFolderLock(out):
        _LAST_RUN_DIR[0] = out
        return _run(run, system, out, progress, execution, observers)


def _run(run, system, out, progress, execution, observers):
    keep = execution is not None
    if execution is None:
        execution = build_execution(system)
    units = execution.units
    extra = list(observers)
    if out is not None:
        for unit in units.values():
            if unit.uses_run_dir:
                unit.attach_run_dir(out)
        (out / "summary.json").unlink(missing_ok=True)
        (out / "system.json").write_text(json.dumps(
            {"run": {"name": run.name, "start": run.start, "waypoints": run.waypoints},
             "system": system.to_json()}, indent=2))
        extra.insert(0, CsvRecorder(out / "trajectory.csv"))
    if progress:
        extra.append(ProgressBar(system.stop_time))
    extra.append(ControllerStop())
    wall = time.perf_counter()
    try:
        result = execution.run(system.stop_time, run_parameters(run, system), observers=extra,
                               stop_when=system.stop_when, keep_started=keep)
    except BaseException as exc:
        partial = getattr(exc, "partial_result", None)
        if out is not None and partial is not None and partial.rows:
            # the run folder says why and when it stopped, next to the CSV that kept the rows
            try:
                failed = summarize(partial, run, time.perf_counter() - wall)
            except (KeyError, ValueError, IndexError):
                failed = {"run": run.name, "sim_time": partial.rows[-1][0]}
            failed["error"] = partial.stopped_by
            (out / "summary.json").write_text(json.dumps(failed, indent=2))
        raise
    summary = summarize(result, run, time.perf_counter() - wall)
    summary["system"] = {"step": system.step, "coupling": system.coupling, "stop_time": system.stop_time,
                         "parameters": {n: dict(p) for n, p in system.parameters.items()}}
    for unit in units.values():
        if unit.has_link_stats:
            stats = unit.link_stats()
            summary["link"] = stats
            for key in ("deadline_misses", "jitter_p99_ms", "replay_mismatches"):
                if key in stats:
                    summary[key] = stats[key]
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary, result


def summarize(result, run, wall_time):
    """The run summary the CLI prints with ``--json``.

    Parameters
    ----------
    result : RunResult
        The record; needs ``plant.x``, ``plant.y``, ``plant.theta`` and the controller's
        ``parked``, ``phase``, ``brake_1`` and ``brake_2`` columns.
    run : ScenarioRun
        The run it came from (its name, start and target).
    wall_time : float
        Seconds the run took, copied into the summary.

    Returns
    -------
    dict
        Final pose, position and heading error, time to park, phases, brake switches,
        the fault the controller concluded (``fault``: its name, ``"none"``; ``fault_time``
        [s], None when none), unit metadata and model hash.
    """
    cols = result.columns
    last = result.rows[-1]
    get = {name: last[i] for i, name in enumerate(cols)}
    x, y, th = get["plant.x"], get["plant.y"], get["plant.theta"]
    xf, yf, degf = run.target
    i_parked = cols.index("controller.parked")
    i_phase = cols.index("controller.phase")
    i_b1, i_b2 = cols.index("controller.brake_1"), cols.index("controller.brake_2")
    time_to_park = next((r[0] for r in result.rows if r[i_parked]), None)
    phases = []
    switches = 0
    prev = None
    for r in result.rows:
        name = Phase(int(r[i_phase])).name
        if name != "INIT" and (not phases or phases[-1] != name):
            phases.append(name)
        brakes = (bool(r[i_b1]), bool(r[i_b2]))
        if prev is not None and brakes != prev:
            switches += 1
        prev = brakes
    heading_err = math.degrees(wrap_angle(th - math.radians(degf)))
    meta = result.metadata
    code = int(get.get("controller.fault", 0) or 0)
    return {
        "run": run.name,
        "start": list(run.start),
        "target": list(run.target),
        "final_pose": [x, y, math.degrees(th)],
        "position_error": math.hypot(x - xf, y - yf),
        "heading_error_deg": heading_err,
        "parked": time_to_park is not None,
        "time_to_park": time_to_park,
        "sim_time": last[0],
        "wall_time": wall_time,
        "phases": phases,
        "brake_switches": switches,
        "stopped_by": result.stopped_by,
        "fault": FAULTS[code] if 0 <= code < len(FAULTS) else str(code),
        "fault_time": get["controller.fault_time"] if code else None,
        "csv": str(result.csv_path) if result.csv_path else None,
        "units": meta,
        "model_hash": meta.get("plant", {}).get("model_hash", ""),
    }
