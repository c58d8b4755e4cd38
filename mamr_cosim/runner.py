"""The closed parking loop: system description, running a scenario, the run summary."""

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .errors import ConfigError
from .master import Master
from .model import STOP_REASONS, Phase, wrap_angle
from .units import ModelControllerUnit, ModelPlantUnit

CONNECTIONS = (
    "plant.x -> controller.x",
    "plant.y -> controller.y",
    "plant.theta -> controller.theta",
    "controller.F_d -> plant.F_d",
    "controller.brake_1 -> plant.brake_1",
    "controller.brake_2 -> plant.brake_2",
)
ORDER = ("controller", "plant")
STOP_WHEN = "controller.parked"


@dataclass
class SystemDescription:
    """The closed loop: which unit fills each slot, how they connect, how to step them.

    A slot is a path to an ``.fmu``, ``"model"`` for the in-process model code, or
    an already built unit object.

    Parameters
    ----------
    plant, controller : str, Path or Unit
        What fills each slot: an ``.fmu`` file with the variables of MamrPlant
        (SmcController), ``"model"``, or any :class:`~mamr_cosim.units.Unit`
        (e.g. the serial hardware adapter, or a user's own unit).
    plant_parameters, controller_parameters : dict
        FMU parameters by name, set in every run on top of the run's own
        (start pose on the plant, waypoints on the controller).
    connections : tuple of str
        ``"unit.output -> unit.input"`` couplings (default: pose to the
        controller, drive force and brakes to the plant).
    order : tuple of str
        Gauss-Seidel stepping order (default: controller, then plant).
    step : float
        Communication step h [s].
    coupling : str
        ``"gauss-seidel"`` or ``"jacobi"``.
    stop_time : float
        Time limit of a run [s].
    stop_when : str
        Recorded Boolean output that ends a run when true (default ``controller.parked``).
    """

    plant: object = "build/fmus/MamrPlant.fmu"
    controller: object = "build/fmus/SmcController.fmu"
    plant_parameters: dict = field(default_factory=dict)
    controller_parameters: dict = field(default_factory=dict)
    connections: tuple = CONNECTIONS
    order: tuple = ORDER
    step: float = 0.01
    coupling: str = "gauss-seidel"
    stop_time: float = 60.0
    stop_when: str = STOP_WHEN

    def to_json(self):
        """A JSON-able dict (unit objects are named by their kind).

        Returns
        -------
        dict
            Every field; a slot holding a unit object becomes its class name.
        """
        d = asdict(self)
        for slot in ("plant", "controller"):
            v = getattr(self, slot)
            d[slot] = str(v) if isinstance(v, (str, Path)) else type(v).__name__
        d["connections"] = list(self.connections)
        d["order"] = list(self.order)
        return d

    @classmethod
    def from_json(cls, data):
        """Inverse of :meth:`to_json` (slots must be paths or ``"model"``).

        Parameters
        ----------
        data : dict
            Field name -> value, as :meth:`to_json` writes it; missing fields take
            their defaults.

        Returns
        -------
        SystemDescription

        Raises
        ------
        ConfigError
            When ``data`` has a key that is not a field.
        """
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"system description has unknown keys: {', '.join(sorted(unknown))}")
        return cls(**data)


def make_unit(slot, spec):
    """Build the unit for one slot of the system.

    Parameters
    ----------
    slot : str
        ``"plant"`` or ``"controller"`` (also the unit's instance name).
    spec : str, Path or Unit
        An ``.fmu`` path, ``"model"``, a unit object (returned as it is), or for
        the plant what the hardware adapter accepts (see :mod:`mamr_cosim.hil`).

    Returns
    -------
    Unit
    """
    from .units import Unit

    if isinstance(spec, Unit):
        return spec
    if spec == "model":
        return ModelPlantUnit(slot) if slot == "plant" else ModelControllerUnit(slot)
    text = str(spec)
    if text.endswith(".fmu"):
        from .fmi import FmuUnit
        return FmuUnit(text, slot)
    if slot == "plant":
        from .hil import ReplayPlantUnit, SerialPlantUnit
        if text.startswith("replay:"):
            return ReplayPlantUnit(text[len("replay:"):], slot)
        return SerialPlantUnit(text, slot)
    raise ConfigError(f"{slot}: '{text}' is neither an .fmu file nor 'model'")


def run_parameters(run, system):
    """FMU parameters of both slots for one ScenarioRun (radians for angles).

    Parameters
    ----------
    run : ScenarioRun
        Gives the plant's start pose (``x0``, ``y0``, ``theta0``) and the controller's
        ``waypoints``.
    system : SystemDescription
        Its ``plant_parameters`` and ``controller_parameters`` are set on top (and win
        over the run's for the same name).

    Returns
    -------
    dict
        ``{"plant": {...}, "controller": {...}}``.
    """
    x0, y0, deg0 = run.start
    plant = {"x0": x0, "y0": y0, "theta0": math.radians(deg0)}
    plant.update(system.plant_parameters)
    controller = {"waypoints": run.waypoint_string()}
    controller.update(system.controller_parameters)
    return {"plant": plant, "controller": controller}


def run_scenario(run, system=None, out_dir=None, progress=False):
    """Co-simulate one :class:`~mamr_cosim.scenarios.ScenarioRun`; return its summary dict.

    Writes ``trajectory.csv``, ``system.json`` and ``summary.json`` into ``out_dir``
    when given (the CSV as the run goes).

    Parameters
    ----------
    run : ScenarioRun
        Start pose and waypoints.
    system : SystemDescription, optional
        The closed loop (default: the FMUs in ``build/fmus``).
    out_dir : str or Path, optional
        Folder for the run's files.
    progress : bool, optional
        Show a progress bar on stderr.

    Returns
    -------
    tuple
        ``(summary, result)``: the :func:`summarize` dict and the :class:`~mamr_cosim.master.RunResult`.
    """
    system = system or SystemDescription()
    units = {slot: make_unit(slot, getattr(system, slot)) for slot in ("plant", "controller")}
    master = Master(units, system.connections, system.order, system.step, system.coupling)
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for unit in units.values():
            if hasattr(unit, "attach_run_dir"):
                unit.attach_run_dir(out)
        (out / "system.json").write_text(json.dumps(
            {"run": {"name": run.name, "start": run.start, "waypoints": run.waypoints},
             "system": system.to_json()}, indent=2))
    wall = time.perf_counter()
    try:
        result = master.run(system.stop_time, run_parameters(run, system), stop_when=system.stop_when,
                            csv_path=out / "trajectory.csv" if out is not None else None,
                            progress=progress)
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
    link = getattr(units["plant"], "link_stats", None)
    if link is not None:
        stats = link()
        summary["link"] = stats
        if "deadline_misses" in stats:
            summary["deadline_misses"] = stats["deadline_misses"]
            summary["jitter_p99_ms"] = stats["jitter_p99_ms"]
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary, result


def _stopped_by(result, last):
    """The master's reason, or the controller's ``stop_reason`` when it gave up (issue 12)."""
    reason = int(last.get("controller.stop_reason", 0) or 0)
    if reason and result.stopped_by != "condition":
        return f"controller: {STOP_REASONS.get(reason, reason)}"
    return result.stopped_by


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
        unit metadata and model hash.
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
        "stopped_by": _stopped_by(result, get),
        "csv": str(result.csv_path) if result.csv_path else None,
        "units": meta,
        "model_hash": meta.get("plant", {}).get("model_hash", ""),
    }
