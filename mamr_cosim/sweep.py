"""Capture-volume and Monte Carlo sweeps: many parking manoeuvres on a Dask cluster.

A sweep file (TOML) names axes over the start pose, the target, the FMU
parameters (``[plant]``, ``[controller]``, ``[sensor]``: a ``[sensor]`` axis puts the
MocapSensor between plant and controller) and the communication step (``[sweep] step``).
Each axis is fixed, a grid (a list, or ``{min, max, n}``) or random
(``{uniform = [lo, hi]}``, ``{normal = [mean, sd]}``, ``{choice = [...]}``); a random or
grid axis with ``times = "name"`` is that factor times the quantity ``name`` of the same
section (``mu_s_1 = {uniform = [1.0, 1.3], times = "mu_k_1"}``).  The
manoeuvres are the Cartesian product of the grid axes, with ``samples`` random
draws at every grid point, drawn from ``numpy.random.default_rng(seed)`` in
manoeuvre order, so the same file always gives the same manoeuvres.

Every manoeuvre is one Dask task.  Each thread of a worker process builds its
own two FMU units once and then resets them (fmi2Reset and a new
initialisation) between manoeuvres; pythonfmu's fmi2Reset creates a new slave
object, so nothing of the previous manoeuvre survives.  The client writes one
CSV row per finished manoeuvre and flushes it at once; ``resume`` reads the
rows back and runs only the manoeuvres that have none.  A manoeuvre that fails
(an FMU error, the wall-clock limit, a worker that died on it repeatedly) is a
row with ``error`` set, not a failed sweep.  A task that did not run to an
outcome (cancelled, or the connection to the scheduler lost) is no row: the
sweep stops with :class:`SweepAborted` and ``resume`` runs those manoeuvres.
"""

import asyncio
import contextlib
import csv
import hashlib
import io
import itertools
import json
import logging
import math
import os
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field, fields
from pathlib import Path

from . import defaults
from .cosim.manipulators import WallClockLimit
from .errors import ConfigError, CosimError
from .model import ControllerParams, PlantParams, SensorParams
from .model.interface import CONTROLLER_PARAMETERS, PLANT_PARAMETERS
from .parking.clearance import COLLISION_AT_REST
from .parking.outcome import ROW_COLUMNS
from .record import CsvWriter

RESULTS = "results.csv"
MANIFEST = "sweep.json"

POSE_KEYS = ("x", "y", "deg")
PLANT_KEYS = tuple(f.name for f in fields(PlantParams))
CONTROLLER_KEYS = tuple(f.name for f in fields(ControllerParams))
SENSOR_KEYS = tuple(f.name for f in fields(SensorParams))
SECTIONS = {"start": POSE_KEYS, "target": POSE_KEYS, "plant": PLANT_KEYS, "controller": CONTROLLER_KEYS,
            "sensor": SENSOR_KEYS}
#: the column of a communication step drawn per manoeuvre (``[sweep] step`` as an axis)
STEP = "step"
SWEEP_KEYS = {"name": str, "seed": int, "samples": int, "stop_time": float, "step": float,
              "coupling": str, "wall_limit": float, "units": str, "clearance": float}
#: what runs the manoeuvres: the FMUs, or the same model code in-process (bit-identical, faster)
UNIT_KINDS = ("fmu", "model")
DEFAULTS = {"start": {"x": 0.0, "y": 1.0, "deg": 30.0}, "target": {"x": 2.0, "y": 0.0, "deg": 0.0}}

OUTCOME_COLUMNS = ROW_COLUMNS + ("setup", "setup_time", "run_time", "cpu_time", "worker", "error")
#: the columns a sweep with ``[[obstacle]]`` tables adds: the executed clearance of every manoeuvre
CLEARANCE_COLUMNS = ("min_clearance", "collision", "via_points", "planning_time")
#: the input columns of a sweep with ``[[course]]`` tables: the set, the draw, its obstacles' specs
COURSE_COLUMNS = ("course", "pair", "obstacles")
#: the outcome columns such a sweep adds: the planner's refusal, a mover meeting the robot at rest
COURSE_OUTCOME_COLUMNS = ("refused", "collision_while_at_rest", "planning_cpu_time")


# ------------------------------------------------------------------ the sweep file
@dataclass(frozen=True)
class Axis:
    """One swept quantity: ``kind`` is ``fixed``, ``grid`` or a random distribution."""

    column: str
    kind: str
    values: tuple = ()
    times: str = ""      # column of the quantity this axis is a factor of ("" = absolute)

    def describe(self):
        out = {"kind": self.kind, "values": list(self.values)}
        if self.times:
            out["times"] = self.times
        return out


def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number (got {value!r})")
    return float(value)


#: sweep columns of String parameters: a text value or a list of texts (a grid)
_TEXT_COLUMNS = frozenset(f"{unit}.{v.name}" for unit, table in (("plant", PLANT_PARAMETERS),
                                                                 ("controller", CONTROLLER_PARAMETERS))
                          for v in table if v.type == "String")


def _axis(column, value, section=None):
    where = f"sweep file: {column}"
    text = column in _TEXT_COLUMNS      # a String parameter (the plant's fault)
    if text and isinstance(value, str):
        return Axis(column, "fixed", (value,))
    if isinstance(value, dict) and "times" in value:
        value = dict(value)
        ref = value.pop("times")
        keys = SECTIONS.get(section, ())
        if not isinstance(ref, str) or ref not in keys:
            raise ConfigError(f"{where}.times must name a quantity of [{section}] (got {ref!r})")
        axis = _axis(column, value, section)
        if axis.kind == "fixed":
            raise ConfigError(f"{where}.times needs a grid or a random factor, not a fixed value")
        return Axis(axis.column, axis.kind, axis.values, _column(section, ref))
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"{where} is an empty list; give at least one value")
        if text and all(isinstance(v, str) for v in value):
            return Axis(column, "grid", tuple(value))
        return Axis(column, "grid", tuple(_number(v, where) for v in value))
    if isinstance(value, dict):
        keys = set(value)
        if keys == {"min", "max", "n"}:
            lo, hi = _number(value["min"], where + ".min"), _number(value["max"], where + ".max")
            n = value["n"]
            if not isinstance(n, int) or isinstance(n, bool) or n < 1:
                raise ConfigError(f"{where}.n must be a whole number >= 1 (got {n!r})")
            grid = (lo,) if n == 1 else tuple(lo + (hi - lo) * i / (n - 1) for i in range(n))
            return Axis(column, "grid", grid)
        if len(keys) == 1 and keys <= {"uniform", "normal", "choice"}:
            kind = keys.pop()
            args = value[kind]
            if not isinstance(args, list) or not args:
                raise ConfigError(f"{where}.{kind} must be a list of numbers")
            args = tuple(_number(v, f"{where}.{kind}") for v in args)
            if kind in ("uniform", "normal") and len(args) != 2:
                raise ConfigError(f"{where}.{kind} takes two numbers, "
                                  + ("[low, high]" if kind == "uniform" else "[mean, standard deviation]"))
            if kind == "uniform" and not args[0] <= args[1]:
                raise ConfigError(f"{where}.uniform must be [low, high] with low <= high (got {list(args)})")
            if kind == "normal" and args[1] < 0:
                raise ConfigError(f"{where}.normal standard deviation must be >= 0 (got {args[1]})")
            return Axis(column, kind, args)
        raise ConfigError(f"{where} must be a number, a list (grid), {{min, max, n}} (grid), "
                          f"{{uniform = [lo, hi]}}, {{normal = [mean, sd]}} or {{choice = [...]}} "
                          f"(got keys {', '.join(sorted(keys)) or 'none'})")
    return Axis(column, "fixed", (_number(value, where),))


def _column(section, key):
    return f"{section}_{key}" if section in ("start", "target") else f"{section}.{key}"


@dataclass
class Sweep:
    """A parsed sweep file.

    Attributes
    ----------
    axes : list of Axis
        In file order: start, target, plant, controller.
    """

    name: str = "sweep"
    seed: int = None
    samples: int = 1
    stop_time: float = defaults.STOP_TIME
    step: float = defaults.STEP
    coupling: str = defaults.COUPLING
    wall_limit: float = 120.0
    units: str = "fmu"
    parameters: dict = field(default_factory=dict)   # every manoeuvre's, under the swept ones (--params)
    axes: list = field(default_factory=list)
    source: str = ""
    obstacles: tuple = ()      # the specs of the [[obstacle]] tables, the same for every manoeuvre
    clearance: float = 0.05    # what the plan around them keeps [m]
    course: tuple = ()         # the CourseSet of each [[course]] table: random starts, targets, obstacles

    @property
    def random_axes(self):
        return [a for a in self.axes if a.kind in ("uniform", "normal", "choice")]

    @property
    def parameter_columns(self):
        return [a.column for a in self.axes if "." in a.column]

    @property
    def step_columns(self):
        """``["step"]`` when the communication step is drawn per manoeuvre, else ``[]``."""
        return [a.column for a in self.axes if a.column == STEP]

    @property
    def sensed(self):
        """The MocapSensor sits between plant and controller (``--params`` or ``[sensor]`` axes)."""
        return "sensor" in self.parameters or any(a.column.startswith("sensor.") for a in self.axes)

    @property
    def columns(self):
        pose = [_column(s, k) for s in ("start", "target") for k in POSE_KEYS]
        if self.course:
            return (["id", "sample", *COURSE_COLUMNS] + pose + self.step_columns + self.parameter_columns
                    + list(OUTCOME_COLUMNS) + list(CLEARANCE_COLUMNS) + list(COURSE_OUTCOME_COLUMNS))
        return (["id", "sample"] + pose + self.step_columns + self.parameter_columns + list(OUTCOME_COLUMNS)
                + (list(CLEARANCE_COLUMNS) if self.obstacles else []))

    def __len__(self):
        if self.course:
            return sum(c.rows for c in self.course)
        n = self.samples
        for a in self.axes:
            if a.kind == "grid":
                n *= len(a.values)
        return n

    def manoeuvres(self):
        """Every manoeuvre as a dict of its input columns (``id`` counts from 0)."""
        import numpy as np

        rng = np.random.default_rng(self.seed if self.seed is not None else 0)
        if self.course:
            return self._course_manoeuvres(rng)
        grid = [a for a in self.axes if a.kind == "grid"]
        out = []
        for point in itertools.product(*(a.values for a in grid)):
            chosen = dict(zip((a.column for a in grid), point, strict=True))
            for sample in range(self.samples):
                m = {"id": len(out), "sample": sample}
                self._draw_axes(m, rng, chosen)
                out.append(m)
        return out

    def _draw_axes(self, m, rng, chosen=None):
        """Set the axes of manoeuvre ``m`` in file order: fixed, the grid point ``chosen``, random draws."""
        for a in self.axes:
            if a.kind == "fixed":
                m[a.column] = a.values[0]
            elif a.kind == "grid":
                m[a.column] = chosen[a.column]
            elif a.kind == "uniform":
                m[a.column] = float(rng.uniform(*a.values))
            elif a.kind == "normal":
                m[a.column] = float(rng.normal(*a.values))
            elif a.kind == "choice":
                m[a.column] = float(a.values[int(rng.integers(len(a.values)))])
        for a in self.axes:
            if a.times:
                m[a.column] *= m[a.times]      # a factor of another quantity

    def _course_manoeuvres(self, rng):
        """The rows of the ``[[course]]`` sets: each draw, then (paired) the same without obstacles."""
        from .course import draw

        out = []
        pair = 0
        for index, spec in enumerate(self.course):
            for k in range(spec.samples):
                d = draw(spec, self.seed, index, k, clearance=self.clearance, horizon=self.stop_time)
                m = {"id": len(out), "sample": k, "course": spec.name, "pair": pair, "obstacles": d.specs}
                for section, pose in (("start", d.start), ("target", d.target)):
                    m.update({_column(section, key): v for key, v in zip(POSE_KEYS, pose, strict=True)})
                self._draw_axes(m, rng)
                out.append(m)
                if spec.paired:
                    out.append({**m, "id": len(out), "obstacles": ""})
                pair += 1
        return out

    def settings(self):
        """Everything that decides the results (for the manifest and the fingerprint)."""
        out = {"name": self.name, "seed": self.seed, "samples": self.samples, "stop_time": self.stop_time,
               "step": self.step, "coupling": self.coupling, "wall_limit": self.wall_limit,
               "units": self.units, "parameters": self.parameters,
               "axes": {a.column: a.describe() for a in self.axes}}
        if self.obstacles:          # (a sweep without obstacles keeps its fingerprint)
            out.update(obstacles=list(self.obstacles), clearance=self.clearance)
        if self.course:
            out.update(course=[c.describe() for c in self.course], clearance=self.clearance)
        return out


def parse_sweep(text, source="<sweep>"):
    """Parse sweep-file TOML text into a :class:`Sweep`."""
    data = _load_toml(text, source)
    unknown = set(data) - set(SECTIONS) - {"sweep", "obstacle", "course"}
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {', '.join(sorted(unknown))}; "
                          f"use [sweep], [start], [target], [plant], [controller], [[obstacle]], [[course]]")
    course = _course_tables(data, source)
    head = data.get("sweep", {})
    if not isinstance(head, dict):
        raise ConfigError(f"{source}: 'sweep' must be a table [sweep]")
    sweep = Sweep(name=Path(source).stem if source != "<sweep>" else "sweep", source=str(source))
    _read_settings(sweep, head, source)
    _read_quantities(sweep, data, course, source)
    _check_draws(sweep, head, course, source)
    sweep.obstacles = _obstacle_tables(data.get("obstacle", []), source)
    if sweep.clearance < 0:
        raise ConfigError(f"{source}: sweep.clearance must be zero or positive (got {sweep.clearance})")
    return sweep


def _load_toml(text, source):
    """The TOML text as a dict (tomllib; tomli on Python 3.10)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        try:
            import tomli as tomllib
        except ImportError:
            raise ConfigError("sweep files need Python 3.11 (tomllib) or the tomli package") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None


def _read_settings(sweep, head, source):
    """The ``[sweep]`` table onto ``sweep``, checked (a swept ``step`` becomes an axis)."""
    for key, value in head.items():
        typ = SWEEP_KEYS.get(key)
        if key == STEP and isinstance(value, (list, dict)):
            # a communication step per manoeuvre: an axis of its own
            axis = _axis(STEP, value)
            lows = axis.values if axis.kind != "normal" else ()
            if axis.kind == "normal" or min(lows) <= 0:
                raise ConfigError(f"{source}: sweep.step must be positive: a grid, "
                                  f"{{uniform = [lo, hi]}} or {{choice = [...]}} of steps > 0")
            sweep.axes.append(axis)
            continue
        if typ is None:
            raise ConfigError(f"{source}: unknown key sweep.{key}; known: {', '.join(SWEEP_KEYS)}")
        if typ is float:
            value = _number(value, f"sweep.{key}")
        elif not isinstance(value, typ) or isinstance(value, bool):
            raise ConfigError(f"{source}: sweep.{key} must be {'a whole number' if typ is int else 'text'} "
                              f"(got {value!r})")
        setattr(sweep, key, value)
    if sweep.samples < 1:
        raise ConfigError(f"{source}: sweep.samples must be >= 1 (got {sweep.samples})")
    for key in ("stop_time", "step", "wall_limit"):
        if getattr(sweep, key) <= 0:
            raise ConfigError(f"{source}: sweep.{key} must be positive (got {getattr(sweep, key)})")
    if sweep.coupling not in defaults.COUPLINGS:
        raise ConfigError(f"{source}: sweep.coupling must be gauss-seidel or jacobi (got {sweep.coupling!r})")
    if sweep.units not in UNIT_KINDS:
        raise ConfigError(f"{source}: sweep.units must be {' or '.join(UNIT_KINDS)} (got {sweep.units!r})")


def _read_quantities(sweep, data, course, source):
    """An axis per quantity of ``[start]``, ``[target]``, ``[plant]``, ... (a course draws the
    starts and targets itself); a factor's axis must name an absolute one."""
    for section, keys in SECTIONS.items():
        given = data.get(section, {})
        if not isinstance(given, dict):
            raise ConfigError(f"{source}: '{section}' must be a table [{section}]")
        for key in given:
            if key not in keys:
                raise ConfigError(f"{source}: [{section}] has no quantity '{key}'; known: {', '.join(keys)}")
        if course and section in DEFAULTS:
            continue    # the course draws the starts and targets
        values = {**DEFAULTS.get(section, {}), **given}
        for key in (keys if section in DEFAULTS else given):
            sweep.axes.append(_axis(_column(section, key), values[key], section))
    columns = {a.column: a for a in sweep.axes}
    for a in sweep.axes:
        if a.times and (a.times not in columns or columns[a.times].times):
            raise ConfigError(f"{source}: {a.column} is a factor of {a.times}, which must be an "
                              f"absolute axis of the same sweep file")


def _check_draws(sweep, head, course, source):
    """A course's draws (no grid, its own samples, a seed), a seed for random axes, some manoeuvres."""
    if course:
        if any(a.kind == "grid" for a in sweep.axes) or "samples" in head:
            raise ConfigError(f"{source}: a sweep with [[course]] tables has no grid axes and no "
                              f"sweep.samples (each [[course]] table gives its samples)")
        if sweep.seed is None:
            raise ConfigError(f"{source}: [[course]] tables need sweep.seed (a whole number) "
                              f"so the course is reproducible")
        sweep.course = course
    if sweep.random_axes and sweep.seed is None:
        raise ConfigError(f"{source}: random axes need sweep.seed (a whole number) "
                          f"so the sweep is reproducible")
    if len(sweep) == 0:
        raise ConfigError(f"{source}: the sweep has no manoeuvres")


def _course_tables(data, source):
    """The :class:`~mamr_cosim.course.CourseSet` of every ``[[course]]`` table, checked."""
    from .course import course_set

    tables = data.get("course", [])
    if not tables:
        return ()
    if not isinstance(tables, list):
        raise ConfigError(f"{source}: a course is [[course]] tables (one per set of draws)")
    for section in ("start", "target", "obstacle"):
        if section in data:
            raise ConfigError(f"{source}: [[course]] tables draw the starts, targets and obstacles; "
                              f"remove the [{section}] table")
    sets = tuple(course_set(t, f"{source}: [[course]] {i + 1}") for i, t in enumerate(tables))
    names = [c.name for c in sets]
    if len(set(names)) != len(names):
        raise ConfigError(f"{source}: [[course]] tables need different names (got {', '.join(names)})")
    return sets


def _obstacle_tables(tables, source):
    """The specs of ``[[obstacle]]`` tables (``spec = "circle:X,Y,R"``), checked."""
    from .model.obstacles import ObstacleError, parse_obstacle

    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ConfigError(f"{source}: obstacles are [[obstacle]] tables with spec = \"circle:X,Y,R\" "
                          "or \"box:X,Y,W,H,DEG\"")
    specs = []
    for i, table in enumerate(tables):
        if set(table) != {"spec"} or not isinstance(table["spec"], str):
            raise ConfigError(f"{source}: [[obstacle]] {i + 1} must have exactly one key, spec = "
                              "\"circle:X,Y,R\" or \"box:X,Y,W,H,DEG\" (optionally @VX,VY)")
        try:
            parse_obstacle(table["spec"])
        except ObstacleError as exc:
            raise ConfigError(f"{source}: [[obstacle]] {i + 1}: {exc}") from None
        specs.append(table["spec"])
    return tuple(specs)


def load_sweep(path):
    """Read and parse a sweep file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"sweep file not found: {path}") from None
    return parse_sweep(text, str(path))


# ------------------------------------------------------------------ on a worker
class _Loop:
    """One worker thread's closed loop: its units built once, reset for every manoeuvre."""

    def __init__(self, job):
        from .parking.run import build_execution

        self.system = _system(job, {})
        self.execution = build_execution(self.system)

    def run(self, m, job):
        from .parking.manoeuvre import Manoeuvre
        from .parking.run import execute

        run = Manoeuvre(f"m{m['id']}", tuple(m[f"start_{k}"] for k in POSE_KEYS),
                        (tuple(m[f"target_{k}"] for k in POSE_KEYS) + (0,),))
        swept = {}
        for col, value in m.items():
            unit, dot, name = col.partition(".")
            if dot:
                swept.setdefault(unit, {})[name] = value
        obstacles = job.get("obstacles")
        if "course" in m:           # this draw's obstacles (none on its paired row)
            obstacles = [spec for spec in m["obstacles"].split(";") if spec]
        plan = None
        if obstacles:               # the via points around them (a refusal is the row's error)
            from .planning.route import plan_manoeuvre

            controller = {**job.get("parameters", {}).get("controller", {}), **swept.get("controller", {})}
            t_plan, cpu_plan = time.perf_counter(), time.process_time()
            try:
                run, plan = plan_manoeuvre(run, obstacles, job["clearance"], controller)
            except ConfigError as exc:      # a refusal's time counts too (the course's p99)
                exc.planning_time = time.perf_counter() - t_plan
                exc.planning_cpu_time = time.process_time() - cpu_plan
                raise
        setup = "reset" if self.execution.started else "start"
        t0, cpu = time.perf_counter(), time.process_time()
        outcome, result = execute(run, _system(job, swept), execution=self.execution,
                                  manipulators=[WallClockLimit(job["wall_limit"])])
        total, cpu = time.perf_counter() - t0, time.process_time() - cpu
        if plan is not None:
            outcome.extra.update(via_points=len(plan.via), planning_time=plan.planning_time,
                                 planning_cpu_time=plan.cpu_time)
        return outcome, setup, total - result.wall_time, result.wall_time, cpu


def _job(sweep, paths):
    """What a worker needs to build its loop: units, connections, stepping, base parameters."""
    from .parking.roles import CONNECTIONS, ORDER, SENSED_CONNECTIONS, SENSED_ORDER

    fmu = sweep.units == "fmu"
    units = {"controller": paths["SmcController"] if fmu else "model",
             "plant": paths["MamrPlant"] if fmu else "model"}
    connections, order = CONNECTIONS, ORDER
    if sweep.sensed:
        units["sensor"] = paths["MocapSensor"] if fmu else "model"
        connections, order = SENSED_CONNECTIONS, SENSED_ORDER
    job = {"units": units, "connections": connections, "order": order, "parameters": sweep.parameters,
           "step": sweep.step, "coupling": sweep.coupling, "stop_time": sweep.stop_time,
           "wall_limit": sweep.wall_limit}
    if sweep.obstacles:
        job.update(obstacles=list(sweep.obstacles), clearance=sweep.clearance)
    if sweep.course:                # every row brings its own obstacles
        job.update(clearance=sweep.clearance)
    return job


def _system(job, swept):
    from .parking.roles import CONNECTIONS
    from .parking.system import SystemDescription

    parameters = {n: dict(p) for n, p in job.get("parameters", {}).items()}
    for n, values in swept.items():
        parameters.setdefault(n, {}).update(values)
    return SystemDescription(units=job["units"], parameters=parameters, step=job["step"],
                             connections=job.get("connections", CONNECTIONS), order=job.get("order"),
                             coupling=job["coupling"], stop_time=job["stop_time"])


#: loops (loaded units) one thread keeps, one per communication step
_MAX_LOOPS = 12

# The loaded FMUs, per thread: a worker with several threads runs manoeuvres at the
# same time, and one Master (its units, their FMU instances) steps one run at a time.
_LOCAL = threading.local()


def _loops():
    """This thread's loops, by FMU paths and stepping."""
    loops = getattr(_LOCAL, "loops", None)
    if loops is None:
        loops = _LOCAL.loops = {}
    return loops


def _worker_name():
    return f"{socket.gethostname()}:{os.getpid()}"


def run_manoeuvre(m, job):
    """Run one manoeuvre on this thread's loop; return its CSV row (never raises for a failed run)."""
    row = dict(m)
    course = "course" in m
    extra = (CLEARANCE_COLUMNS + COURSE_OUTCOME_COLUMNS if course
             else CLEARANCE_COLUMNS if job.get("obstacles") else ())
    row.update({k: "" for k in OUTCOME_COLUMNS + extra})
    row["worker"] = _worker_name()
    if STEP in m:
        job = {**job, "step": m[STEP]}     # this manoeuvre's communication step
    key = (tuple(job["units"].items()), tuple(job.get("connections", ())), job["step"], job["coupling"])
    t0 = time.perf_counter()
    try:
        loops = _loops()
        loop = loops.get(key)
        if loop is None:
            if len(loops) >= _MAX_LOOPS:
                # steps drawn per manoeuvre: keep the units of a few steps loaded, not of all
                old = loops.pop(next(iter(loops)))
                with contextlib.suppress(Exception):
                    old.execution.stop()
            loop = loops[key] = _Loop(job)
        outcome, setup, setup_time, run_time, cpu_time = loop.run(m, job)
    except Exception as exc:  # an FMU error, the wall-clock limit, bad parameters: a row, not a crash
        text = " ".join(str(exc).split()) or type(exc).__name__
        if course and _is_refusal(exc):    # refused before anything moved: an outcome of the course
            row.update(parked=False, refused=text, planning_time=exc.planning_time,
                       planning_cpu_time=exc.planning_cpu_time, run_time=time.perf_counter() - t0)
            return row
        row.update(error=f"{type(exc).__name__}: {text}", run_time=time.perf_counter() - t0)
        return row
    row.update(outcome.as_row(), setup=setup, setup_time=setup_time, run_time=run_time, cpu_time=cpu_time)
    if "via_points" in outcome.extra:
        c = outcome.extra.get("min_clearance")
        row.update(min_clearance="" if c is None else c, collision=outcome.extra.get("collision", False),
                   via_points=outcome.extra["via_points"], planning_time=outcome.extra["planning_time"])
    if course:
        row.update(collision=outcome.extra.get("collision", False),
                   collision_while_at_rest=outcome.stopped_by == COLLISION_AT_REST,
                   planning_cpu_time=outcome.extra.get("planning_cpu_time", ""))
    return row


def _is_refusal(exc):
    """The planner refused the manoeuvre (a start or target meeting an obstacle, no route)."""
    from .planning.planner import PlanningError

    return isinstance(exc, PlanningError) and hasattr(exc, "planning_time")


def _check_worker(paths):
    """Run on each worker before a sweep: can it read the FMUs?"""
    missing = [p for p in paths if not os.path.isfile(p)]
    return {"worker": _worker_name(), "missing": missing}


# ------------------------------------------------------------------ the results file
class ResultsFile:
    """``results.csv``: read the finished rows back, append new ones (each flushed at once)."""

    def __init__(self, path, columns):
        self.path = Path(path)
        self.columns = list(columns)
        self._writer = None

    def finished(self):
        """Rows already in the file, by id; repairs a last line cut off by a crash."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return {}
        raw = self.path.read_bytes()
        if not raw.endswith(b"\n"):
            cut = raw.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(cut)
            raw = raw[:cut]
        reader = csv.reader(io.StringIO(raw.decode()))
        header = next(reader, None)
        if header is None:
            return {}
        if header != self.columns:
            raise ConfigError(f"{self.path} has other columns than this sweep file gives; "
                              f"use a new --out folder")
        rows = {}
        for values in reader:
            if len(values) != len(header):
                continue
            row = dict(zip(header, values, strict=True))
            rows[int(row["id"])] = row
        return rows

    def open(self):
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._writer = CsvWriter(self.path, self.columns, flush_rows=1, append=not new)

    def write(self, row):
        self._writer.write([row.get(c, "") for c in self.columns])

    def close(self):
        if self._writer is not None:
            self._writer.close()


def read_results(path):
    """``results.csv`` as a list of dicts with numbers parsed (``None`` for empty cells)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    text = {"phases", "stopped_by", "fault", "setup", "worker", "error", "course", "obstacles", "refused"}
    out = []
    for r in rows:
        d = {}
        for k, v in r.items():
            if k in text:
                d[k] = v
            elif v == "":
                d[k] = None
            elif v in ("True", "False"):
                d[k] = v == "True"
            else:
                try:
                    d[k] = float(v)
                except ValueError:
                    d[k] = v        # a text parameter swept (plant.fault)
        d["id"] = int(d["id"])
        out.append(d)
    return out


# ------------------------------------------------------------------ the client
@dataclass
class SweepReport:
    """What :func:`run_sweep` did."""

    total: int
    already_done: int
    ran: int
    errors: int
    parked: int
    wall_time: float
    results: Path
    workers: int

    @property
    def complete(self):
        """Every manoeuvre of the sweep has a row."""
        return self.already_done + self.ran == self.total

    @property
    def rate(self):
        """Manoeuvres per second of this invocation."""
        return self.ran / self.wall_time if self.wall_time > 0 else float("nan")


def _fingerprint(sweep, model_hash):
    blob = json.dumps({"settings": sweep.settings(), "model_hash": model_hash}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# The worker processes of our LocalCluster share the terminal's process group, so Ctrl-C
# reaches them too; it is for the client, which stops the sweep and closes the cluster.
# Without this every worker process prints a KeyboardInterrupt traceback of its own.  The
# workers started with the cluster inherit SIGINT ignored (see _sigint_ignored); one that
# the nanny starts again later (after it died) runs this preload first thing.
IGNORE_SIGINT = "import signal; signal.signal(signal.SIGINT, signal.SIG_IGN)"


@contextlib.contextmanager
def _sigint_ignored():
    """Ignore SIGINT in this process meanwhile: processes started now inherit it ignored.

    Python keeps an inherited SIG_IGN for SIGINT (and asyncio then installs no handler),
    so the worker processes never turn Ctrl-C into a traceback.  Ctrl-C while the cluster
    starts (a second or two) is ignored; once it runs, Ctrl-C stops the sweep.
    """
    import signal

    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is None:
        yield  # signal.signal works in the main thread only; a handler not set from Python stays
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


class SweepAborted(CosimError):
    """The sweep stopped before every manoeuvre had an outcome (not a manoeuvre's own error)."""


def _client(client, workers, scheduler):
    """The Dask client to use and what to close afterwards."""
    from dask.distributed import Client, LocalCluster

    if client is not None:
        return client, []
    if scheduler:
        try:
            c = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); "
                              f"start one with 'dask scheduler' and give its tcp:// address") from None
        return c, [c]
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise ConfigError(f"--workers must be >= 1 (got {n})")
    # the scheduler's HTTP server on a free port (":0"; with None it still binds 8787 and warns
    # "Port 8787 is already in use" next to another cluster); the workers log errors only: a
    # task cancelled on Ctrl-C is no news
    with _sigint_ignored():
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               preload=[IGNORE_SIGINT], silence_logs=logging.ERROR)
        try:
            c = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    return c, [c, cluster]


def run_sweep(sweep, out_dir, fmu_dir=None, client=None, workers=None, scheduler=None, resume=False,
              progress=True, on_row=None):
    """Run every manoeuvre of ``sweep`` not yet in ``out_dir/results.csv``.

    Parameters
    ----------
    sweep : Sweep or path
        The sweep, or its TOML file.
    out_dir : path
        Gets ``results.csv`` (one row per manoeuvre, written as each finishes) and
        ``sweep.json`` (the settings, the model hash, the manoeuvre count).
    fmu_dir : path, optional
        Where the FMUs are (built here when missing or stale; default the per-user cache,
        :func:`~mamr_cosim.fmu.build.default_fmu_dir`).  Every worker must be able to read
        this path.
    client : dask.distributed.Client, optional
        Use this client; otherwise connect to ``scheduler`` or start a LocalCluster
        of ``workers`` processes (default: one per CPU) with one thread each.
    resume : bool
        Continue a sweep in ``out_dir``; without it an existing results file is an error.
    on_row : callable, optional
        Called with each row dict after it is on disk.

    Returns
    -------
    SweepReport
    """
    from .cosim.fmi import FmuUnit
    from .fmu.build import ensure_fmus

    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {k: str(Path(p).resolve()) for k, p in ensure_fmus(fmu_dir).items()}
    model_hash = FmuUnit(paths["MamrPlant"], "plant").metadata()["model_hash"]
    fingerprint = _fingerprint(sweep, model_hash)
    manifest = out / MANIFEST
    results = ResultsFile(out / RESULTS, sweep.columns)
    if manifest.exists() or results.path.exists():
        if not resume:
            raise ConfigError(f"{out} already holds a sweep; pass --resume to continue it "
                              f"or choose another --out")
        if manifest.exists():
            old = json.loads(manifest.read_text())
            if old.get("fingerprint") != fingerprint:
                why = ("the model changed since (model hash "
                       f"{old.get('model_hash')} -> {model_hash})" if old.get("model_hash") != model_hash
                       else "it was started from a different sweep file")
                raise ConfigError(f"cannot resume the sweep in {out}: {why}; use a new --out folder")
    manifest.write_text(json.dumps({"fingerprint": fingerprint, "model_hash": model_hash,
                                    "manoeuvres": len(sweep), "fmus": paths, "source": sweep.source,
                                    "settings": sweep.settings()}, indent=2))
    done = results.finished()
    todo = [m for m in sweep.manoeuvres() if m["id"] not in done]
    report = SweepReport(total=len(sweep), already_done=len(done), ran=0, errors=0, parked=0, wall_time=0.0,
                         results=results.path, workers=0)
    if todo:
        job = _job(sweep, paths)
        results.open()
        try:
            _run_on_dask(todo, job, results, report, client, workers, scheduler, progress, on_row)
        finally:
            results.close()
    return report


def _run_on_dask(todo, job, results, report, client, workers, scheduler, progress, on_row):
    from dask.distributed import as_completed
    from tqdm import tqdm

    client, owned = _client(client, workers, scheduler)
    futures = []
    bar = None
    try:
        client.wait_for_workers(1, timeout=60)
        checks = client.run(_check_worker, [p for p in job["units"].values() if str(p).endswith(".fmu")])
        report.workers = len(checks)
        for addr, check in checks.items():
            if check["missing"]:
                raise ConfigError(f"worker {addr} cannot read {check['missing'][0]}; put --fmu-dir on a "
                                  f"filesystem every worker shares")
        token = uuid.uuid4().hex[:8]
        keys = [f"manoeuvre-{token}-{m['id']}" for m in todo]
        t0 = time.perf_counter()
        futures = client.map(run_manoeuvre, todo, job=job, key=keys, pure=False)
        by_key = {f.key: m for f, m in zip(futures, todo, strict=True)}
        if progress:
            bar = tqdm(total=report.total, initial=report.already_done, unit="manoeuvre", file=sys.stderr,
                       dynamic_ncols=True, smoothing=0.1)
        for future in as_completed(futures):
            row = _row_of(future, by_key[future.key], report)
            future.release()
            results.write(row)
            report.ran += 1
            report.errors += bool(row.get("error"))
            report.parked += row.get("parked") is True
            report.wall_time = time.perf_counter() - t0
            if bar is not None:
                bar.update(1)
                bar.set_postfix(parked=report.parked, errors=report.errors, refresh=False)
            if on_row is not None:
                on_row(row)
    except BaseException:
        stopped = True
        raise
    else:
        stopped = False
    finally:
        if bar is not None:
            bar.close()
        pending = [f for f in futures if not f.done()]
        if pending and client.status == "running":
            client.cancel(pending)
        # a client closed while it tries to reach a lost scheduler logs the cancelled
        # attempt as an error with a traceback; the one-line SweepAborted says it all
        with _quiet("distributed.client") if stopped else contextlib.nullcontext():
            for obj in owned:
                obj.close()


@contextlib.contextmanager
def _quiet(*loggers):
    levels = {name: logging.getLogger(name).level for name in loggers}
    for name in loggers:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)


def _describe(exc):
    return f"{type(exc).__name__}: {' '.join(str(exc).split()) or 'no message'}"


def _row_of(future, m, report):
    """The row of a completed future, or :class:`SweepAborted` when the task has no outcome.

    Only what running the manoeuvre gave is a row: the worker's row (it carries an
    FMU error itself), or an exception of the task (``status == "error"``: raised by
    :func:`run_manoeuvre`, or ``KilledWorker`` after the workers running it died
    repeatedly, or the outcome of running it again after the worker that had finished it
    died before the result was fetched).  A cancelled task, a result lost with the connection to the
    scheduler, or a failure to fetch it leaves the manoeuvre without a row, for
    ``--resume`` to run.
    """
    if future.status == "error":
        row = dict(m)
        row["error"] = _describe(future.exception())
        return row
    try:
        # a task that finished on a worker killed before its result was fetched is run again
        # (status "pending" or "lost" now): result() waits for that outcome; a cancelled one
        # raises why (e.g. FutureCancelledError: scheduler-connection-lost)
        return future.result()
    except (Exception, asyncio.CancelledError) as exc:
        reason = getattr(exc, "reason", None)  # FutureCancelledError: e.g. scheduler-connection-lost
        why = (f"Dask cancelled manoeuvre {m['id']} ({reason})" if reason
               else f"manoeuvre {m['id']} got no outcome from Dask ({_describe(exc)})")
        left = report.total - report.already_done - report.ran
        done = report.already_done + report.ran
        raise SweepAborted(f"the sweep stopped after {done} of {report.total} manoeuvres: {why}; "
                           f"the {left} manoeuvres without a row run with --resume") from exc
