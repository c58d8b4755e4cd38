"""The one run function: a manoeuvre on a system, its record and its outcome.

Every run goes through :func:`execute` (or :func:`run_scenario`, the same with the outcome
as its summary dict): the command line, the Python API, ``verify``, the SSP run, the sweep
worker, the envelope and fault studies and HIL runs (the serial adapter is a unit of the
system).  It writes ``trajectory.csv`` (as the run goes), ``system.json`` and
``summary.json`` into the run folder, which no other run may write at the same time; the
new record replaces the folder's old one only once the run has started
(:mod:`mamr_cosim.parking.run_folder`: a setup failure leaves the old record whole).
"""

import json
import math
import os
import time
from pathlib import Path

from ..cosim.execution import CsvRecorder, Execution, Manipulator, ProgressBar
from ..errors import ConfigError
from ..model import STOP_REASONS
from ..model.controller import DRIVE_FAULT_STOP
from ..model.obstacles import format_obstacle
from ..model.params import OBSTACLES, PLANT, POSE, WAYPOINTS
from . import run_folder
from .clearance import ClearanceWatch, ObstaclePoses
from .movers import MOVERS_UNIT, PathSource, shape_of, with_movers
from .outcome import OutcomeRecorder
from .system import SystemDescription

__all__ = ["ControllerStop", "RunFolderLock", "build_execution", "execute", "last_run_dir", "run_parameters",
           "run_scenario", "stop_label", "tuning_warnings"]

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
    substep = system.plant_parameters.get(PLANT.substep.name)
    if isinstance(substep, (int, float)) and substep > TUNED_SUBSTEP_MAX:
        lines.append(f"plant substep {substep:g} s is above {TUNED_SUBSTEP_MAX:g} s; friction and pivots "
                     "are resolved coarsely")
    return lines


def stop_label(reason):
    """The run's ``stopped_by`` for the controller's ``stop_reason`` (nonzero).

    ``"drive fault"`` for :data:`~mamr_cosim.model.controller.DRIVE_FAULT_STOP`, the reason as it
    is for a robot blocked by a moving obstacle (``"blocked: ..."``), else
    ``"controller: <reason>"`` (:data:`~mamr_cosim.model.controller.STOP_REASONS`).
    """
    reason = int(reason)
    if reason == DRIVE_FAULT_STOP or str(STOP_REASONS.get(reason, "")).startswith("blocked"):
        return STOP_REASONS[reason]
    return f"controller: {STOP_REASONS.get(reason, reason)}"


class ControllerStop(Manipulator):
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
    """Parameters of every unit for one manoeuvre (radians for angles).

    Parameters
    ----------
    run : Manoeuvre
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
    params["plant"] = dict(zip(POSE.names, (x0, y0, math.radians(deg0)), strict=True))
    params["controller"] = {WAYPOINTS.name: run.waypoint_string()}
    movers = [o for o in run.obstacles if o.moving and not o.path]
    if movers:      # the controller yields to them (fixed ones are in the planned via points)
        params["controller"][OBSTACLES.name] = ";".join(format_obstacle(o) for o in movers)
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


def execute(manoeuvre, system=None, out_dir=None, progress=False, execution=None, observers=(),
            manipulators=()):
    """Co-simulate one :class:`~mamr_cosim.parking.manoeuvre.Manoeuvre` on a system: the one run function.

    Parameters
    ----------
    manoeuvre : Manoeuvre
        Start pose and waypoints.
    system : SystemDescription, optional
        The closed loop (default: the FMUs in the per-user cache).
    out_dir : str or Path, optional
        Run folder: ``trajectory.csv`` (written as the run goes), ``system.json``,
        ``summary.json`` (also after a failure), and what units keep there (a HIL frame log).
        The new record replaces the folder's old one (all of it) once the run has started;
        a failure before leaves the folder as it was (:mod:`~mamr_cosim.parking.run_folder`).
    progress : bool, optional
        Show a progress bar on stderr.
    execution : Execution, optional
        An execution of ``system`` to reuse (its units are reset, not loaded again, and
        stay started for the next run; the caller stops it).  Default: a new one, stopped
        at the end.
    observers : sequence of Observer, optional
        More observers of the run (after the recorder and before the progress bar).
    manipulators : sequence of Manipulator, optional
        More stop conditions or overrides (before the controller's own stop and the
        system's ``stop_when``).

    Returns
    -------
    tuple
        ``(outcome, result)``: the :class:`~mamr_cosim.parking.outcome.Outcome` and the
        :class:`~mamr_cosim.cosim.execution.RunResult`.
    """
    system = system or SystemDescription()
    out = Path(out_dir) if out_dir is not None else None
    if out is None:
        return _run(manoeuvre, system, None, progress, execution, observers, manipulators)
    _refuse_replay_into_its_folder(system, out)
    existed = out.is_dir()
    try:
        with RunFolderLock(out):
            _LAST_RUN_DIR[0] = out
            return _run(manoeuvre, system, out, progress, execution, observers, manipulators)
    except BaseException:
        if not existed:
            _remove_if_empty(out)    # a run that failed in setup leaves no empty folder either
        raise


def _refuse_replay_into_its_folder(system, out):
    """A replay of ``OUT/frames.log`` into ``OUT`` would replace the log it replays: refused."""
    for name, spec in system.units.items():
        text = str(spec)
        if text.startswith("replay:") and Path(text[len("replay:"):]).resolve().parent == out.resolve():
            raise ConfigError(f"{name}: {text} is the frame log of run folder {out}, which this run "
                              "would replace; give another --out")


def _remove_if_empty(folder):
    try:
        folder.rmdir()
    except OSError:
        pass


def run_scenario(run, system=None, out_dir=None, progress=False, execution=None, observers=(),
                 manipulators=()):
    """:func:`execute` with the outcome as the summary dict (``summary.json``).

    Parameters
    ----------
    run : Manoeuvre
        Start pose and waypoints.
    system, out_dir, progress, execution, observers, manipulators
        As for :func:`execute`.

    Returns
    -------
    tuple
        ``(summary, result)``: :meth:`Outcome.as_summary` and the
        :class:`~mamr_cosim.cosim.execution.RunResult`.
    """
    outcome, result = execute(run, system, out_dir, progress, execution, observers, manipulators)
    return outcome.as_summary(), result


def _with_path_movers(run, system):
    """A mover on a path is tracked: the controller sees its pose and velocity, not its path."""
    followers = [(i, o) for i, o in enumerate(run.obstacles) if o.path]
    if not followers:
        return system
    return with_movers(system, [shape_of(o, i) for i, o in followers], PathSource([o for _, o in followers]))


def _run(run, system, out, progress, execution, observers, manipulators):
    keep = execution is not None
    if execution is None:
        system = _with_path_movers(run, system)
        execution = build_execution(system)
    elif any(o.path for o in run.obstacles) and MOVERS_UNIT not in execution.units:
        raise ConfigError(f"run '{run.name}': a mover on a path needs its own execution (a movers unit)")
    units = execution.units
    recorder = OutcomeRecorder(run)
    extra = [*observers, recorder]
    obstacles = run.obstacles
    movers = units.get(MOVERS_UNIT)
    tracked = movers.shapes if getattr(movers, "measured", False) else ()
    # after the controller's own stop, so that a collision at the same step is the reason
    watch = [ClearanceWatch(obstacles, tracked=tracked)] if obstacles or tracked else []
    switch = None
    if out is not None:
        work = run_folder.incoming(out)
        for unit in units.values():
            if unit.uses_run_dir:
                unit.attach_run_dir(work)
        (work / "system.json").write_text(json.dumps(
            {"run": run.to_json(), "system": system.to_json()}, indent=2))
        switch = run_folder.RecordSwitch(work, out, units)
        poses = ObstaclePoses(obstacles) if any(o.moving for o in obstacles) else None
        extra[:0] = [switch, CsvRecorder(out / "trajectory.csv", extra=poses)]
    if progress:
        extra.append(ProgressBar(system.stop_time))
    wall = time.perf_counter()
    try:
        result = execution.run(system.stop_time, run_parameters(run, system), observers=extra,
                               manipulators=[*manipulators, ControllerStop(), *watch],
                               stop_when=system.stop_when, keep_started=keep)
    except BaseException as exc:
        partial = getattr(exc, "partial_result", None)
        if switch is not None and not switch.switched:
            run_folder.discard(switch.work)       # failed in setup: the old record stays whole
        elif out is not None and partial is not None and partial.rows:
            # the run folder says why and when it stopped, next to the CSV that kept the rows
            try:
                failed = recorder.outcome(partial, time.perf_counter() - wall).as_summary()
            except (KeyError, ValueError, IndexError, AttributeError):
                failed = {"run": run.name, "sim_time": partial.rows[-1][0]}
            failed["error"] = partial.stopped_by
            (out / "summary.json").write_text(json.dumps(failed, indent=2))
        raise
    outcome = recorder.outcome(result, time.perf_counter() - wall)
    # the executed clearance of the true pose (null and false without obstacles)
    outcome.extra.update(watch[0].summary() if watch else {"min_clearance": None, "collision": False})
    outcome.extra["system"] = {"step": system.step, "coupling": system.coupling,
                               "stop_time": system.stop_time,
                               "parameters": {n: dict(p) for n, p in system.parameters.items()}}
    for unit in units.values():
        if unit.has_link_stats:
            stats = unit.link_stats()
            outcome.extra["link"] = stats
            for key in ("deadline_misses", "jitter_p99_ms", "replay_mismatches"):
                if key in stats:
                    outcome.extra[key] = stats[key]
    if out is not None:
        (out / "summary.json").write_text(json.dumps(outcome.as_summary(), indent=2))
    return outcome, result
