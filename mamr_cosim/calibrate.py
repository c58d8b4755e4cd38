"""Fit plant parameters to logged runs: ``mamr-cosim calibrate``.

A logged run gives the commands the robot was sent and the poses it was measured at.
The commands are replayed through the pure plant model (:class:`mamr_cosim.model.Plant`,
the code the MamrPlant FMU carries), held over each interval as the master holds them,
and :func:`scipy.optimize.least_squares` moves the named parameters until the simulated
poses match the measured ones.

The fit uses *multiple shooting*: each run is cut into segments of about ``segment``
seconds, and every segment starts from its own pose and velocity (x, y, theta, u, omega),
which are free variables of the fit, initialised from the measured poses.  An event the
model does not have (a slip on a dusty patch, a bump) then spoils one segment, not the
rest of the run, and an error in one parameter cannot grow over the whole run.

Intervals come from the Jacobian at the optimum: cov = s^2 (J^T J)^-1 for the parameters,
with the segment variables eliminated (Schur complement), s^2 the residual variance.  The
residuals are weighted by the noise of each run, estimated from a first fit.

See docs/calibration.md for the formats, the method and its limits.
"""

import bisect
import csv
import json
import math
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

from .errors import ConfigError
from .model import ParameterError, Plant, PlantParams
from .model.params import UNSET

#: columns of a plain CSV log (docs/calibration.md)
CSV_COLUMNS = ("time", "F_d", "brake_1", "brake_2", "x", "y", "theta")
#: (kinetic, static) friction coefficients the plant requires in that order: common, Brake 1, Brake 2
_FRICTION_PAIRS = (("mu_k", "mu_s"), ("mu_k_1", "mu_s_1"), ("mu_k_2", "mu_s_2"))
#: default segment length of the multiple shooting [s]
SEGMENT = 1.0
#: pose telemetry of the HIL adapter is sampled this long before each communication point [s]
#: unless the run's plant parameters say otherwise (mamr_cosim.hil.adapter.LINK_PARAMETERS)
HIL_TELEMETRY_LEAD = 0.002
#: correlation above which two fitted parameters are reported as not told apart
CORRELATION_WARN = 0.95
#: samples of the local fit that estimates a segment's initial velocity
VELOCITY_WINDOW = 9
#: most passes of the optimiser (one to estimate the noise, then restarts while the cost falls)
MAX_PASSES = 6
#: segment length of the first, continuation pass [s]
SHORT_SEGMENT = 0.3
#: distances (in conditional standard deviations) at which the interval check probes the cost
PROFILE_STEPS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 12.0, 16.0)


def plant_parameter_names():
    """Names of the plant parameters (the fields of :class:`~mamr_cosim.model.PlantParams`).

    Returns
    -------
    list of str
    """
    return [f.name for f in fields(PlantParams)]


def _defaults():
    return {f.name: getattr(PlantParams(), f.name) for f in fields(PlantParams)}


def make_params(values):
    """PlantParams from a dict of values (unknown names refused).

    Parameters
    ----------
    values : dict
        Parameter name -> value.

    Returns
    -------
    PlantParams

    Raises
    ------
    ConfigError
        For an unknown name or a value the model refuses.
    """
    known = set(plant_parameter_names())
    for k in values:
        if k not in known:
            raise ConfigError(f"'{k}' is not a plant parameter; known: {', '.join(plant_parameter_names())}")
    try:
        return PlantParams(**{k: v if isinstance(v, str) else float(v) for k, v in values.items()})
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"plant parameters: {exc}") from None


# ----------------------------------------------------------------------------- loading
@dataclass
class LoggedRun:
    """One logged run, as the fit replays it.

    Attributes
    ----------
    name : str
        Name shown in reports (the run folder or CSV file).
    t : list of float
        Breakpoints t_0 < t_1 < ... [s]; the commands are constant between two.
    F_d, brake_1, brake_2 : list
        Command on [t[i], t[i+1]) (one fewer than breakpoints).
    sample_at : list of int
        For each measured pose, the breakpoint it was measured at.
    pose : list of tuple
        Measured (x, y, theta) [m, m, rad].
    params : dict
        Plant parameters the run's system set (a run folder's system.json), for reference.
    source : str
        What was read.
    lead : float
        How long before each logged time the pose was sampled [s].
    timing : str
        ``"grid"`` (the master's communication points) or ``"device"`` (the robot's clock,
        from a HIL frame log).
    """

    name: str
    t: list
    F_d: list
    brake_1: list
    brake_2: list
    sample_at: list
    pose: list
    params: dict = field(default_factory=dict)
    source: str = ""
    lead: float = 0.0
    timing: str = "grid"

    @property
    def sample_times(self):
        """Times of the measured poses [s]."""
        return [self.t[i] for i in self.sample_at]

    @property
    def duration(self):
        """Time from the first to the last measured pose [s]."""
        return self.t[self.sample_at[-1]] - self.t[self.sample_at[0]]


def _read_table(path):
    """(header, rows of floats) of a CSV file; ConfigError when it is not a numeric table."""
    try:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            header = [h.strip() for h in next(reader, [])]
            rows = []
            for n, r in enumerate(reader, 2):
                if not r:
                    continue
                if len(r) != len(header):
                    raise ConfigError(f"'{path}' line {n} has {len(r)} fields, the header {len(header)}")
                try:
                    rows.append([float(v) for v in r])
                except ValueError:
                    raise ConfigError(f"'{path}' line {n} holds a value that is not a number") from None
    except OSError as exc:
        raise ConfigError(f"cannot read '{path}': {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"'{path}' is not a text CSV file") from None
    if not header:
        raise ConfigError(f"'{path}' is empty")
    return header, rows


def _columns(path, header, rows, names):
    missing = [n for n in names if n not in header]
    if missing:
        raise ConfigError(f"'{path}' lacks the column{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(missing)} that calibration needs")
    idx = [header.index(n) for n in names]
    return [[r[i] for r in rows] for i in idx]


def _build(name, source, times, cmd, poses, lead, params):
    """A LoggedRun from grid times, the command in force after each time, and the poses at each time.

    ``cmd[k]`` holds on [times[k], times[k+1]); pose k was sampled at times[k] - lead
    (k >= 1; the first pose is the start, at rest).
    """
    n = len(times)
    # a run that stopped on an error may end in rows without a pose: cut there
    n = next((k for k in range(n) if not all(math.isfinite(v) for v in poses[k])), n)
    if n < 3:
        raise ConfigError(f"'{source}' holds fewer than 3 poses; nothing to fit")
    times = times[:n]
    for k in range(1, n):
        if not times[k] > times[k - 1]:
            raise ConfigError(f"'{source}': time does not increase at row {k + 1} ({times[k]!r})")
    for k in range(n - 1):
        if not all(math.isfinite(v) for v in cmd[k]):
            raise ConfigError(f"'{source}': command at t={times[k]:g} s is not a number")
    lead = max(0.0, min(lead, 0.5 * min(times[k + 1] - times[k] for k in range(n - 1))))
    t, F, b1, b2, sample_at = [times[0]], [], [], [], [0]
    for k in range(1, n):
        c = cmd[k - 1]
        if lead > 0.0:
            t.append(times[k] - lead)
            F.append(c[0])
            b1.append(bool(c[1]))
            b2.append(bool(c[2]))
            sample_at.append(len(t) - 1)
        t.append(times[k])
        F.append(c[0])
        b1.append(bool(c[1]))
        b2.append(bool(c[2]))
        if lead == 0.0:
            sample_at.append(len(t) - 1)
    pose = [tuple(poses[k]) for k in range(n)]
    return LoggedRun(name, t, F, b1, b2, sample_at, pose, params, source, lead)


def load_csv(path, lead=0.0):
    """A plain CSV log: columns ``time, F_d, brake_1, brake_2, x, y, theta``.

    Row k holds the pose measured at ``time`` and the command applied from that time
    to the next row's (docs/calibration.md).  Other columns are ignored.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    lead : float, optional
        The poses were sampled this long before their ``time`` [s].

    Returns
    -------
    LoggedRun
    """
    path = Path(path)
    header, rows = _read_table(path)
    t, F, b1, b2, x, y, th = _columns(path, header, rows, CSV_COLUMNS)
    cmd = list(zip(F, b1, b2, strict=True))
    return _build(path.stem, str(path), t, cmd, list(zip(x, y, th, strict=True)), lead, {})


def _is_hil_slot(slot):
    from .parking.unit_spec import is_robot
    return is_robot(str(slot))


def load_frames_log(path, name=None, params=None):
    """A HIL frame log with the robot's own clock: exact times of each command and each pose.

    Every command the device acts on is answered at once by a TELEMETRY stamped with
    the device's clock at that moment (docs/protocol.md), and every periodic sample is
    stamped when it was taken.  So the log gives, on one clock, when each force and
    brake state took effect and when each pose the master saw was measured, free of the
    host's timing jitter.  Used for run folders whose pose came from the device's
    telemetry (virtual robot, odometry); a pose from another source (motion capture)
    has no device timestamp and the run is read on the master's grid instead.

    Parameters
    ----------
    path : str or Path
        ``frames.log`` of a HIL run folder.
    name : str, optional
        Run name (default: the folder's name).
    params : dict, optional
        Plant parameters recorded with the run.

    Returns
    -------
    LoggedRun or None
        None when the log's samples do not carry the device's pose.
    """
    from .hil import protocol as P
    from .hil.link import frame_log_error, read_frame_log

    path = Path(path)
    commands = {}
    telemetry = []          # (device time [us, unwrapped], message)
    samples = []            # (telemetry index, (x, y, theta))
    wrap = 0
    last_ts = None
    for n, kind, data in read_frame_log(path):
        if kind == "tx":
            if data.type == P.COMMAND:
                commands[data.seq] = data.fields["F_d"]
        elif kind == "rx":
            for m in data:
                if m.type != P.TELEMETRY:
                    continue
                if last_ts is not None and m.timestamp < last_ts and last_ts - m.timestamp > 1 << 31:
                    wrap += 1 << 32
                last_ts = m.timestamp
                telemetry.append((m.timestamp + wrap, m))
        elif kind == "sample":
            if len(data[1]) < 3:
                raise frame_log_error(path, n, "a sample needs x y theta")
            samples.append((len(telemetry) - 1, tuple(data[1][:3])))
    if len(samples) < 3 or not telemetry:
        raise ConfigError(f"frame log '{path}' holds fewer than 3 samples")
    for i, pose in samples:
        if i < 0:
            return None
        f = telemetry[i][1].fields
        if not f["status"] & P.ST_POSE_VALID or any(
                abs(a - b) > 1e-9 for a, b in zip(pose, (f["x"], f["y"], f["theta"]), strict=True)):
            return None
    first = samples[0][0]
    # the outputs in force from each telemetry on (the device answers each change at once)
    times, cmd = [], []
    for ts, m in telemetry[first:]:
        st = m.fields["status"]
        if st & P.ST_SAFE or not st & P.ST_COMMANDED:
            c = (0.0, True, True)
        else:
            c = (float(commands.get(m.fields["last_seq"], 0.0)), bool(st & P.ST_BRAKE_1),
                 bool(st & P.ST_BRAKE_2))
        t = (ts - telemetry[first][0]) * 1e-6
        if times and t <= times[-1]:
            cmd[-1] = c                 # same microsecond: the later state wins
            continue
        times.append(t)
        cmd.append(c)
    t0 = telemetry[first][0]
    index = {first + k: bisect.bisect_right(times, (ts - t0) * 1e-6 + 1e-12) - 1
             for k, (ts, _) in enumerate(telemetry[first:])}
    sample_at, pose, seen = [], [], set()
    for i, p in samples:
        j = index[i]
        if j in seen:               # a stale sample: the same measurement twice
            continue
        seen.add(j)
        sample_at.append(j)
        pose.append(p)
    last = sample_at[-1]
    return LoggedRun(name or path.parent.name, times[:last + 1], [c[0] for c in cmd[:last]],
                     [c[1] for c in cmd[:last]], [c[2] for c in cmd[:last]], sample_at, pose,
                     dict(params or {}), str(path), 0.0, "device")


def load_run_dir(path, lead=None, timing="auto"):
    """A run folder the project wrote (``trajectory.csv`` and ``system.json``).

    The commands are the outputs connected to ``plant.F_d``, ``plant.brake_1`` and
    ``plant.brake_2`` (system.json's connections; default ``controller.*``), the poses
    ``plant.x``, ``plant.y``, ``plant.theta``.  With Gauss-Seidel coupling and the
    commanding unit stepped before the plant (the default) row k+1 holds the command of
    [t_k, t_k+1); otherwise row k.

    Parameters
    ----------
    path : str or Path
        The run folder.
    lead : float, optional
        Pose sampled this long before each communication point [s]; default: the
        adapter's telemetry lead for a HIL run (a serial port in the plant slot), else 0.
    timing : str, optional
        ``"auto"`` (default): the robot's clock from ``frames.log`` when the folder has one
        whose poses came from the device (:func:`load_frames_log`), else the master's grid;
        ``"grid"`` or ``"device"`` to choose.

    Returns
    -------
    LoggedRun
    """
    path = Path(path)
    if timing not in ("auto", "grid", "device"):
        raise ConfigError(f"timing must be auto, grid or device (got {timing!r})")
    csv_path = path / "trajectory.csv"
    if not csv_path.is_file():
        raise ConfigError(f"run folder '{path}' has no trajectory.csv")
    system = {}
    sys_path = path / "system.json"
    if sys_path.is_file():
        try:
            system = json.loads(sys_path.read_text()).get("system", {})
        except (ValueError, AttributeError):
            raise ConfigError(f"'{sys_path}' is not a system description (JSON)") from None
    feeds = {}
    for c in system.get("connections", ["controller.F_d -> plant.F_d", "controller.brake_1 -> plant.brake_1",
                                        "controller.brake_2 -> plant.brake_2"]):
        src, _, dst = (s.strip() for s in str(c).partition("->"))
        feeds[dst] = src
    inputs = [feeds.get(f"plant.{n}", f"controller.{n}") for n in ("F_d", "brake_1", "brake_2")]
    header, rows = _read_table(csv_path)
    cols = _columns(csv_path, header, rows, ["time", *inputs, "plant.x", "plant.y", "plant.theta"])
    t, F, b1, b2, x, y, th = cols
    order = list(system.get("order", ["controller", "plant"]))
    source_unit = inputs[0].partition(".")[0]
    shifted = (system.get("coupling", "gauss-seidel") == "gauss-seidel" and source_unit in order
               and "plant" in order and order.index(source_unit) < order.index("plant"))
    raw = list(zip(F, b1, b2, strict=True))
    cmd = raw[1:] + raw[-1:] if shifted else raw
    plant_params = dict(system.get("parameters", {}).get("plant", {}))
    if lead is None:
        lead = float(plant_params.get("telemetry_lead", HIL_TELEMETRY_LEAD)) if _is_hil_slot(
            system.get("units", {}).get("plant", "model")) and system else 0.0
    physics = {k: v for k, v in plant_params.items() if k in set(plant_parameter_names())}
    frames = path / "frames.log"
    if timing != "grid" and frames.is_file():
        run = load_frames_log(frames, path.name, physics)
        if run is not None:
            return run
    if timing == "device":
        raise ConfigError(f"run folder '{path}' has no frame log with the device's poses; use timing grid")
    return _build(path.name, str(path), t, cmd, list(zip(x, y, th, strict=True)), lead, physics)


def load_run(path, lead=None, timing="auto"):
    """A run folder or a plain CSV log (see :func:`load_run_dir`, :func:`load_csv`).

    Parameters
    ----------
    path : str or Path
        Folder with trajectory.csv, or a .csv file.
    lead : float, optional
        Pose sampled this long before each logged time [s].
    timing : str, optional
        For a run folder: ``"auto"``, ``"grid"`` or ``"device"`` (see :func:`load_run_dir`).

    Returns
    -------
    LoggedRun
    """
    path = Path(path)
    if path.is_dir():
        return load_run_dir(path, lead, timing)
    if path.is_file():
        return load_csv(path, lead or 0.0)
    raise ConfigError(f"'{path}' is neither a run folder nor a CSV file")


def read_params_file(path):
    """The ``[plant]`` section of a parameter file (:func:`mamr_cosim.params_file.load_params`).

    Parameters
    ----------
    path : str or Path
        A TOML parameter file; its other sections are checked but not used here.

    Returns
    -------
    dict
        Plant parameter name -> value.
    """
    from .params_file import load_params

    return dict(load_params(path).get("plant", {}))


# ----------------------------------------------------------------------------- the model replay
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class _Segment:
    run: int
    a: int            # first sample
    c: int            # one past the last sample


def _segments(run, run_index, segment):
    """Cut the samples of ``run`` into pieces of about ``segment`` seconds (at least 3 samples)."""
    ts = run.sample_times
    out = []
    a = 0
    n = len(ts)
    while a < n:
        c = a + 1
        while c < n and ts[c] - ts[a] < segment - 1e-9:
            c += 1
        if n - c < 3:          # too little left for a segment of its own: join it to this one
            c = n
        out.append(_Segment(run_index, a, c))
        a = c
    return out


def _initial_state(run, seg):
    """(x, y, theta, u, omega) at the segment's first sample from a local fit of the poses."""
    import numpy as np

    a = seg.a
    c = min(seg.c, a + VELOCITY_WINDOW)
    x0, y0, th0 = run.pose[a]
    if c - a < 3:
        return [x0, y0, th0, 0.0, 0.0]
    ts = np.array(run.sample_times[a:c]) - run.sample_times[a]
    P = np.array(run.pose[a:c])
    th = np.unwrap(P[:, 2])
    deg = 2 if c - a >= 4 else 1
    dx = np.polyfit(ts, P[:, 0], deg)[-2]
    dy = np.polyfit(ts, P[:, 1], deg)[-2]
    dth = np.polyfit(ts, th, deg)[-2]
    u = math.cos(th0) * dx + math.sin(th0) * dy
    return [x0, y0, th0, float(u), float(dth)]


def _hold_stuck_wheels(plant, b):
    """Put the velocity on the constraint of the wheels the plant holds stuck.

    A segment's free velocity that violated it would break a stuck wheel loose in the
    first substep (an event the data did not show): a stuck wheel's contact is at rest.
    """
    if plant.stuck_left and plant.stuck_right:
        plant.u = plant.omega = 0.0
    elif plant.stuck_left:
        plant.u = b * plant.omega
    elif plant.stuck_right:
        plant.u = -b * plant.omega


def simulate_segment(run, params, state, a, c, hidden=None, carry=False):
    """Poses of samples ``a`` .. ``c - 1`` simulated from ``state`` at sample ``a``.

    Parameters
    ----------
    run : LoggedRun
        Commands and sample times.
    params : PlantParams
        The plant.
    state : sequence of float
        (x, y, theta, u, omega) at sample ``a``.
    a, c : int
        First sample and one past the last.
    hidden : tuple, optional
        A ``Plant.get_state()`` to start from (which wheels stick, and any other internal
        state of the model); its pose and velocity are replaced by ``state``.  Default:
        at rest, no wheel stuck.
    carry : bool, optional
        Also simulate on to sample ``c`` and return the plant's state there.

    Returns
    -------
    list of tuple, or (list of tuple, tuple)
        (x, y, theta) per sample; with ``carry`` also ``Plant.get_state()`` at sample ``c``
        (None when ``c`` is past the end of the run).
    """
    plant = Plant(params)
    if hidden is not None:
        plant.set_state(hidden)
    plant.x, plant.y, plant.theta = float(state[0]), float(state[1]), float(state[2])
    plant.u, plant.omega = float(state[3]), float(state[4])
    if hidden is None and a == 0:
        # a run starts at rest; a brake on at the start holds its wheel
        plant.stuck_left, plant.stuck_right = bool(run.brake_1[0]), bool(run.brake_2[0])
    _hold_stuck_wheels(plant, params.b)
    out = [(plant.x, plant.y, plant.theta)]
    t, F, b1, b2, at = run.t, run.F_d, run.brake_1, run.brake_2, run.sample_at
    i = at[a]
    step = plant.step
    end = min(c + 1, len(at)) if carry else c
    for s in range(a + 1, end):
        target = at[s]
        while i < target:
            step(F[i], b1[i], b2[i], t[i + 1] - t[i])
            i += 1
        if s < c:
            out.append((plant.x, plant.y, plant.theta))
    if carry:
        return out, (plant.get_state() if c < len(at) else None)
    return out


def simulate_free(run, params):
    """The whole run simulated from its first measured pose at rest (no restarts).

    Parameters
    ----------
    run : LoggedRun
    params : PlantParams

    Returns
    -------
    list of tuple
        (x, y, theta) per sample.
    """
    x, y, th = run.pose[0]
    return simulate_segment(run, params, (x, y, th, 0.0, 0.0), 0, len(run.pose))


def replay(run, unit, parameters=None):
    """Drive a plant unit (an FMU, the model) with a run's logged commands; poses at its samples.

    The unit starts at the run's first measured pose, at rest, and steps over each
    interval of constant command (variable steps on a device-timed run).

    Parameters
    ----------
    run : LoggedRun
    unit : Unit
        With inputs ``F_d``, ``brake_1``, ``brake_2`` and outputs ``x``, ``y``, ``theta``
        (:class:`~mamr_cosim.cosim.fmi.FmuUnit` of MamrPlant.fmu,
        :class:`~mamr_cosim.cosim.units.ModelPlantUnit`).
    parameters : dict, optional
        Plant parameters to start the unit with.

    Returns
    -------
    list of tuple
        (x, y, theta) per sample.
    """
    x0, y0, th0 = run.pose[0]
    unit.start(run.t[0], {**(parameters or {}), "x0": x0, "y0": y0, "theta0": th0})
    try:
        unit.bind(["F_d", "brake_1", "brake_2"], ["x", "y", "theta"])
        out = [tuple(unit.get_outputs())]
        i = run.sample_at[0]
        for target in run.sample_at[1:]:
            while i < target:
                unit.set_inputs([run.F_d[i], int(run.brake_1[i]), int(run.brake_2[i])])
                unit.do_step(run.t[i], run.t[i + 1] - run.t[i])
                i += 1
            out.append(tuple(unit.get_outputs()))
    finally:
        unit.stop()
    return out


def pose_rms(run, sim):
    """(position RMS [m], heading RMS [rad]) of simulated against measured poses.

    Parameters
    ----------
    run : LoggedRun
    sim : sequence of (x, y, theta)

    Returns
    -------
    tuple of float
    """
    n = len(sim)
    ep = sum((s[0] - m[0]) ** 2 + (s[1] - m[1]) ** 2 for s, m in zip(sim, run.pose, strict=False))
    eh = sum(_wrap(s[2] - m[2]) ** 2 for s, m in zip(sim, run.pose, strict=False))
    return math.sqrt(ep / n), math.sqrt(eh / n)


# ----------------------------------------------------------------------------- the fit
@dataclass
class FittedParameter:
    """A fitted value with its 95 % interval (value +- half_width)."""

    name: str
    value: float
    initial: float
    std: float
    half_width: float

    def to_json(self):
        """The fields as a dict (``std``/``half_width`` None when infinite)."""
        fin = math.isfinite(self.half_width)
        return {"name": self.name, "value": self.value, "initial": self.initial,
                "std": self.std if fin else None, "ci95": [self.value - self.half_width,
                                                          self.value + self.half_width] if fin else None,
                "half_width_95": self.half_width if fin else None}


@dataclass
class RunFit:
    """Fit figures of one run."""

    name: str
    source: str
    samples: int
    segments: int
    rms_position_before: float
    rms_heading_before: float
    rms_position: float
    rms_heading: float
    free_rms_position_before: float
    free_rms_position: float
    noise_position: float
    noise_heading: float

    def to_json(self):
        """The fields as a dict (RMS in metres and degrees)."""
        return {"name": self.name, "source": self.source, "samples": self.samples, "segments": self.segments,
                "rms_position_m": self.rms_position, "rms_heading_deg": math.degrees(self.rms_heading),
                "rms_position_before_m": self.rms_position_before,
                "rms_heading_before_deg": math.degrees(self.rms_heading_before),
                "free_run_rms_position_m": self.free_rms_position,
                "free_run_rms_position_before_m": self.free_rms_position_before}


@dataclass
class CalibrationResult:
    """What :func:`calibrate` found."""

    parameters: list
    runs: list
    correlation: list
    warnings: list
    values: dict              # every plant parameter the fitted plant has (fitted and fixed)
    fixed: dict               # the non-fitted values that did not come from the defaults
    nfev: int
    wall_time: float
    message: str
    # for the figures: per run, measured / before / after segment-wise and free simulations
    traces: list = field(default_factory=list, repr=False)

    def to_json(self):
        """One JSON-able dict: parameters, runs, correlation, warnings, values."""
        return {"parameters": [p.to_json() for p in self.parameters],
                "runs": [r.to_json() for r in self.runs],
                "correlation": {"names": [p.name for p in self.parameters], "matrix": self.correlation},
                "warnings": list(self.warnings), "plant": dict(self.values), "fixed": dict(self.fixed),
                "model_evaluations": self.nfev, "wall_time": self.wall_time, "message": self.message}


def _check_converged(res, nfev):
    """A one-line error when a least-squares run did not converge."""
    import numpy as np

    if res.status <= 0 or not np.all(np.isfinite(res.x)):
        raise ConfigError(f"the fit did not converge ({res.message.rstrip('.')}, {nfev} evaluations); "
                          "fit fewer parameters, start nearer (--params), or record a run that excites them")


class _Problem:
    """The least-squares problem over (scaled parameters, segment states)."""

    def __init__(self, runs, fit, base, segment, excess=False):
        self.runs = runs
        self.fit = list(fit)
        self.base = dict(base)
        self.segs = []
        for i, r in enumerate(runs):
            self.segs.extend(_segments(r, i, segment))
        self.P = len(self.fit)
        self.pairs = [pair for pair in _FRICTION_PAIRS if pair[1] in self.fit]
        # with ``excess`` a fitted static coefficient is the fit variable mu_s - mu_k, bounded at
        # 0 (calibrate() refits so when the fit ended below mu_k, on the flat side of values())
        self.excess = {s_name: k_name for k_name, s_name in self.pairs} if excess else {}
        x0 = [self.base[n] for n in self.fit]
        self.scale = [abs(v) if v != 0.0 else 1.0 for v in x0]
        x0 = [v - self._kinetic(self.base, n) if n in self.excess else v
              for n, v in zip(self.fit, x0, strict=True)]
        self.z0_params = [v / s for v, s in zip(x0, self.scale, strict=True)]
        self.states0 = [_initial_state(runs[s.run], s) for s in self.segs]
        # residual layout: per segment, its samples, 3 rows each
        self.row0 = []
        n = 0
        for s in self.segs:
            self.row0.append(n)
            n += 3 * (s.c - s.a)
        self.n_res = n
        self.w_pos = [1e3] * len(runs)           # 1 / sigma: 1 mm and 10 mrad to begin with
        self.w_head = [1e2] * len(runs)
        self.last_good = None

    def z0(self):
        import numpy as np

        return np.concatenate([np.array(self.z0_params, dtype=float),
                               np.array(self.states0, dtype=float).ravel()])

    def values(self, zp):
        """The plant parameters for the scaled fit variables ``zp``, projected onto mu_s >= mu_k.

        A static coefficient the optimiser moves below its kinetic one is raised to it (the
        wheel then sticks and slips at the same force, a valid plant), so the cost is flat
        there instead of a wall the trust region cannot see past.
        """
        values = self._raw_values(zp)
        for (_, s_name), short in zip(self.pairs, self.shortfalls(values), strict=True):
            if short > 0.0:
                values[s_name] += short
        return values

    def _raw_values(self, zp):
        values = dict(self.base)
        for n, v, s in zip(self.fit, zp, self.scale, strict=True):
            values[n] = float(v) * s
        for s_name in self.excess:
            values[s_name] += self._kinetic(values, s_name)
        return values

    def _kinetic(self, values, s_name):
        """The kinetic coefficient a static one pairs with (a per-wheel one unset: the common one)."""
        k_name = self.excess[s_name]
        return values[k_name] if values[k_name] != UNSET else values["mu_k"]

    def value_jacobian(self):
        """d(fitted parameter values) / d(scaled fit variables), P x P.

        The scale on the diagonal; a static coefficient also moves with its kinetic one
        when that is fitted (it is the kinetic one plus the fitted excess).
        """
        import numpy as np

        T = np.diag(np.array(self.scale, dtype=float))
        for s_name, k_name in self.excess.items():
            k = k_name if k_name in self.fit else "mu_k" if self.base[k_name] == UNSET else None
            if k in self.fit:
                T[self.fit.index(s_name), self.fit.index(k)] = self.scale[self.fit.index(k)]
        return T

    def shortfalls(self, values):
        """Per fitted static coefficient, how far it lies below its kinetic one (0 when not)."""
        out = []
        for k_name, s_name in self.pairs:
            mu_k = values[k_name] if values[k_name] != UNSET else values["mu_k"]
            out.append(max(0.0, mu_k - values[s_name]) if values[s_name] != UNSET else 0.0)
        return out

    def params(self, zp):
        return PlantParams(**self.values(zp))

    def bounds(self):
        """Lower/upper bounds: a parameter whose model refuses negative values stays >= 0, and so
        does a static coefficient's excess over its kinetic one."""
        import numpy as np

        lo = np.full(self.P + 5 * len(self.segs), -np.inf)
        hi = np.full_like(lo, np.inf)
        for j, n in enumerate(self.fit):
            try:
                PlantParams(**{**self.base, n: -1e-9 * self.scale[j]})
                negative_ok = n not in self.excess      # (an excess over mu_k is >= 0)
            except ParameterError:
                negative_ok = False
            if not negative_ok:
                lo[j] = 0.0
        return lo, hi

    def simulate(self, z):
        """Per segment, the simulated poses; None when the parameters are not a valid plant."""
        try:
            params = self.params(z[:self.P])
        except ParameterError:
            return None
        out = []
        P = self.P
        hidden = None
        for j, s in enumerate(self.segs):
            st = z[P + 5 * j:P + 5 * j + 5]
            if s.a == 0:
                hidden = None          # a run starts at rest
            try:
                sim, hidden = simulate_segment(self.runs[s.run], params, st, s.a, s.c, hidden, carry=True)
            except (ArithmeticError, ValueError):
                return None
            out.append(sim)
        return out

    def residuals(self, z):
        import numpy as np

        sims = self.simulate(z)
        if sims is None:
            return np.full(self.n_res, 1e6)
        res = np.empty(self.n_res)
        for j, s in enumerate(self.segs):
            run = self.runs[s.run]
            wp, wh = self.w_pos[s.run], self.w_head[s.run]
            r0 = self.row0[j]
            for k, (xs, ys, ths) in enumerate(sims[j]):
                xm, ym, thm = run.pose[s.a + k]
                i = r0 + 3 * k
                res[i] = (xs - xm) * wp
                res[i + 1] = (ys - ym) * wp
                res[i + 2] = _wrap(ths - thm) * wh
        return res

    def sparsity(self):
        from scipy.sparse import lil_matrix

        J = lil_matrix((self.n_res, self.P + 5 * len(self.segs)), dtype=int)
        J[:, :self.P] = 1
        for j, s in enumerate(self.segs):
            r0 = self.row0[j]
            J[r0:r0 + 3 * (s.c - s.a), self.P + 5 * j:self.P + 5 * j + 5] = 1
        return J

    def per_run_rms(self, z):
        """Per run (position RMS [m], heading RMS [rad]) of the segment-wise simulation."""
        sims = self.simulate(z)
        out = []
        for i, run in enumerate(self.runs):
            sim = [None] * len(run.pose)
            for j, s in enumerate(self.segs):
                if s.run == i:
                    sim[s.a:s.c] = sims[j]
            out.append(pose_rms(run, sim))
        return out, sims

    def set_weights(self, z):
        """1/sigma per run from the residuals at ``z`` (the noise the fit left)."""
        sims = self.simulate(z)
        for i, run in enumerate(self.runs):
            ep, eh, n = 0.0, 0.0, 0
            for j, s in enumerate(self.segs):
                if s.run != i:
                    continue
                for k, (xs, ys, ths) in enumerate(sims[j]):
                    xm, ym, thm = run.pose[s.a + k]
                    ep += (xs - xm) ** 2 + (ys - ym) ** 2
                    eh += _wrap(ths - thm) ** 2
                    n += 1
            self.w_pos[i] = 1.0 / max(math.sqrt(ep / (2 * n)), 1e-9)
            self.w_head[i] = 1.0 / max(math.sqrt(eh / n), 1e-9)

    def covariance(self, J, fun):
        """Covariance of the scaled parameters with the segment states eliminated.

        Two estimates, the wider one per parameter: s^2 M^-1 (residuals independent), and
        the sandwich M^-1 (sum_j g_j g_j^T) M^-1 G / (G - P) with g_j the score of segment j
        (residuals correlated within a segment, independent between segments: a real-time
        run's timing jitter, a slip, shift many poses of one segment together).

        Returns
        -------
        tuple
            ``(cov, s2, dof, M, bases)``: the covariance (inf where M is singular), the
            residual variance, its degrees of freedom, the reduced normal matrix and per
            segment an orthonormal basis of the range of its state columns.
        """
        import numpy as np

        J = J.toarray() if hasattr(J, "toarray") else np.asarray(J)
        fun = np.asarray(fun, dtype=float)
        P = self.P
        M = np.zeros((P, P))
        B = np.zeros((P, P))
        rank_s = 0
        bases = []
        for j, s in enumerate(self.segs):
            r0 = self.row0[j]
            rows = slice(r0, r0 + 3 * (s.c - s.a))
            Jp = J[rows, :P]
            Js = J[rows, P + 5 * j:P + 5 * j + 5]
            U, sv, _ = np.linalg.svd(Js, full_matrices=False)
            keep = sv > (sv[0] * 1e-9 if sv.size and sv[0] > 0 else np.inf)
            Q = U[:, keep]
            rank_s += int(keep.sum())
            bases.append(Q)
            R = Jp - Q @ (Q.T @ Jp)
            M += R.T @ R
            g = R.T @ fun[rows]
            B += np.outer(g, g)
        dof = max(1, self.n_res - P - rank_s)
        s2 = float(fun @ fun) / dof
        G = len(self.segs)
        d = np.sqrt(np.diag(M))
        cov = np.full((P, P), np.inf)
        self.correlation = None
        if np.all(d > 0):
            C = M / np.outer(d, d)
            if np.linalg.cond(C) < 1e12:
                Mi = np.linalg.inv(C) / np.outer(d, d)
                cov = s2 * Mi
                if G > P:
                    robust = Mi @ B @ Mi * (G / (G - P))
                    # widen each parameter to the larger variance, keeping the correlations of s^2 M^-1
                    f = np.sqrt(np.maximum(1.0, np.diag(robust) / np.diag(cov)))
                    cov = cov * np.outer(f, f)
            else:
                # a combination of the parameters has no effect (mu_k g, say): no interval, but the
                # correlations of the pseudo-inverse still name the parameters that go together
                Ci = np.linalg.pinv(C, rcond=1e-10)
                di = np.sqrt(np.abs(np.diag(Ci)))
                di[di == 0] = 1.0
                self.correlation = Ci / np.outer(di, di)
        return cov, s2, dof, M, bases

    def reduced_cost(self, z, bases):
        """Sum of squares left once the segment states take their linearised best values."""
        r = self.residuals(z)
        total = 0.0
        for j, s in enumerate(self.segs):
            r0 = self.row0[j]
            rs = r[r0:r0 + 3 * (s.c - s.a)]
            Q = bases[j]
            e = rs - Q @ (Q.T @ rs)
            total += float(e @ e)
        return total

    def nonsmooth_factors(self, z, s2, M, bases, q):
        """Per parameter, how much wider the interval must be than the Jacobian says.

        The stick/slip events make the poses a staircase in some parameters (mu_s moves the
        moment a wheel breaks loose by whole substeps), on which the finite-difference
        Jacobian can claim more than the data hold: flat steps the data cannot resolve, and
        jumps.  Each parameter is moved alone (the others fixed, the segment states at their
        linearised best) each way until the reduced sum of squares has risen by q^2 s2, the
        95 % level; that distance (interpolated), over the Jacobian's conditional half width
        q sqrt(s2 / M_ii), is the factor (at least 1).  On a smooth cost it is 1.
        """
        import numpy as np

        q0 = self.reduced_cost(z, bases)
        target = q * q
        factors = []
        for i in range(self.P):
            sig_c = math.sqrt(s2 / M[i, i]) if M[i, i] > 0 else math.inf
            if not math.isfinite(sig_c):
                factors.append(1.0)
                continue
            widest = 0.0
            for side in (1.0, -1.0):
                k_prev, r_prev, width = 0.0, 0.0, None
                for k in PROFILE_STEPS:
                    zz = np.array(z, dtype=float)
                    zz[i] += side * k * sig_c
                    rise = (self.reduced_cost(zz, bases) - q0) / s2
                    if rise >= target:
                        frac = (target - r_prev) / (rise - r_prev) if rise > r_prev else 1.0
                        width = k_prev + (k - k_prev) * min(1.0, max(0.0, frac))
                        break
                    k_prev, r_prev = k, max(rise, r_prev)
                widest = max(widest, PROFILE_STEPS[-1] if width is None else width)
            factors.append(max(1.0, widest / q))
        return factors


def calibrate(runs, fit, params=None, segment=SEGMENT, max_nfev=None, diff_step=1e-2):
    """Fit the plant parameters named in ``fit`` to ``runs``.

    Parameters
    ----------
    runs : sequence of LoggedRun
        From :func:`load_run`.
    fit : sequence of str
        Names of :class:`~mamr_cosim.model.PlantParams` fields to fit.
    params : dict, optional
        Values of the other parameters, and the starting values of the fitted ones
        (default: the model's defaults, then the first run's system.json values).
    segment : float, optional
        Length of a multiple-shooting segment [s].
    max_nfev : int, optional
        Most evaluations of the residuals per pass (default 100 per variable, scipy's).
    diff_step : float, optional
        Relative step of the finite-difference Jacobian (parameters are scaled to 1).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ConfigError
        For an unknown parameter name, starting values the model refuses, data that do
        not determine a parameter, or a fit that does not converge.
    """
    import numpy as np
    from scipy.optimize import least_squares

    wall = time.perf_counter()
    runs = list(runs)
    if not runs:
        raise ConfigError("calibration needs at least one logged run")
    fit = [f.strip() for f in fit if f.strip()]
    known = plant_parameter_names()
    if not fit:
        raise ConfigError("--fit names no parameter")
    for n in fit:
        if n not in known:
            raise ConfigError(f"cannot fit '{n}': not a plant parameter; known: {', '.join(known)}")
        if isinstance(_defaults()[n], str):
            raise ConfigError(f"cannot fit '{n}': it is not a number")
    if len(set(fit)) != len(fit):
        raise ConfigError(f"--fit names a parameter twice: {','.join(fit)}")
    if not (isinstance(segment, (int, float)) and math.isfinite(segment) and segment > 0):
        raise ConfigError(f"segment length must be a positive number of seconds (got {segment!r})")
    base = _defaults()
    base.update(runs[0].params)
    base.update(params or {})
    make_params(base)
    fixed = {k: v for k, v in base.items() if k not in fit and v != _defaults()[k]}
    for n in fit:
        # a per-wheel value left to its common one (mu_k_1 unset: mu_k) starts from that value
        common = n.rsplit("_", 1)[0]
        if base[n] == UNSET and common in base and common != n:
            base[n] = base[common]
    nfev = 0
    start_values = dict(base)
    before = _Problem(runs, fit, start_values, segment)
    lo_b, hi_b = before.bounds()
    rms_before, sims_before = before.per_run_rms(np.clip(before.z0(), lo_b, hi_b))
    if segment > 2 * SHORT_SEGMENT:
        # continuation: short segments first (each a nearly linear problem, so the trust region
        # finds the basin), then the segments asked for from the parameters found
        short = _Problem(runs, fit, base, SHORT_SEGMENT)
        zs = short.z0()
        lo_s, hi_s = short.bounds()
        steps_s = np.full(zs.size, 1e-3)
        steps_s[:short.P] = diff_step
        res = least_squares(short.residuals, np.clip(zs, lo_s, hi_s), jac_sparsity=short.sparsity(),
                            bounds=(lo_s, hi_s), x_scale="jac", diff_step=steps_s, max_nfev=max_nfev,
                            method="trf")
        nfev += res.nfev
        if res.status > 0 and np.all(np.isfinite(res.x)):
            base = dict(base)
            found = short._raw_values(res.x[:short.P])
            for n in fit:
                base[n] = found[n]
    prob = _Problem(runs, fit, base, segment)
    z = prob.z0()
    lo, hi = prob.bounds()
    z = np.clip(z, lo, hi)
    sparsity = prob.sparsity()
    steps = np.full(z.size, 1e-3)
    steps[:prob.P] = diff_step
    res = None
    prev_cost = math.inf
    # pass 1 with nominal weights; then weighted by the noise pass 1 left, restarted while the cost
    # still falls: the stick/slip events make the cost a fine staircase in some parameters, on
    # which one trust-region run can stop early
    for npass in range(MAX_PASSES):
        res = least_squares(prob.residuals, z, jac_sparsity=sparsity, bounds=(lo, hi), x_scale="jac",
                            diff_step=steps, max_nfev=max_nfev, method="trf")
        nfev += res.nfev
        _check_converged(res, nfev)
        z = res.x
        if npass == 0:
            prob.set_weights(z)
            continue
        if prev_cost - res.cost < 0.5:       # half a unit of chi^2: no longer worth another pass
            break
        prev_cost = res.cost
    if any(prob.shortfalls(prob._raw_values(z[:prob.P]))):
        # the fit ended with a static coefficient below its kinetic one, where values() makes
        # the cost flat in it (its Jacobian column zero: a robot with mu_s = mu_k, or a noisy
        # real-time run, "did not determine mu_s"): refit from there with each static one as
        # its excess over the kinetic one, bounded at 0, the segment states and weights kept
        edge = _Problem(runs, fit, {**prob.base, **prob.values(z[:prob.P])}, segment, excess=True)
        edge.w_pos, edge.w_head = prob.w_pos, prob.w_head
        lo, hi = edge.bounds()
        z = np.clip(np.concatenate([np.array(edge.z0_params, dtype=float), z[prob.P:]]), lo, hi)
        res = least_squares(edge.residuals, z, jac_sparsity=edge.sparsity(), bounds=(lo, hi), x_scale="jac",
                            diff_step=steps, max_nfev=max_nfev, method="trf")
        nfev += res.nfev
        _check_converged(res, nfev)
        z, prob = res.x, edge
    cov, s2, dof, M, bases = prob.covariance(res.jac, res.fun)
    from scipy.stats import t as student_t

    q = float(student_t.ppf(0.975, dof))
    if np.all(np.isfinite(cov)):
        f = np.array(prob.nonsmooth_factors(z, s2, M, bases, q))
        cov = cov * np.outer(f, f)
    T = prob.value_jacobian()      # the variables' covariance as the parameters'
    if np.all(np.isfinite(cov)):
        cov = T @ cov @ T.T
    projected = prob.values(z[:prob.P])
    values = [float(projected[n]) for n in fit]
    stds = np.sqrt(np.diag(cov))
    bad = [n for n, mii in zip(fit, np.diag(M), strict=True) if not mii > 0]
    if bad:
        raise ConfigError(f"the runs do not determine {', '.join(bad)} (no effect on the poses); drop it "
                          "from --fit or record a run that excites it (the identify schedule)")
    fitted = [FittedParameter(n, v, start_values[n], float(s), q * float(s))
              for n, v, s in zip(fit, values, stds, strict=True)]
    warnings = []
    if prob.correlation is not None:
        X = T @ prob.correlation @ T.T
        corr = (X / np.outer(np.sqrt(np.diag(X)), np.sqrt(np.diag(X)))).tolist()
        warnings.append("the runs determine only a combination of the fitted parameters: no intervals")
    else:
        corr = (cov / np.outer(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov)))).tolist()
    for i in range(len(fit)):
        for j in range(i + 1, len(fit)):
            if abs(corr[i][j]) > CORRELATION_WARN:
                warnings.append(f"{fit[i]} and {fit[j]} are correlated {corr[i][j]:+.3f}: these runs cannot "
                                "tell them apart (fix one with --params, or add runs that excite them apart)")
    for p in fitted:
        j = fit.index(p.name)
        if lo[j] == 0.0 and z[j] <= 1e-9:
            edge = f"{prob.excess[p.name]} (static = kinetic)" if p.name in prob.excess else "0"
            warnings.append(f"{p.name} ended on its bound {edge}; its interval is not meaningful")
    rms_after, sims_after = prob.per_run_rms(z)
    best = prob.params(z[:prob.P])
    start = make_params(start_values)
    run_fits, traces = [], []
    for i, run in enumerate(runs):
        free_before = simulate_free(run, start)
        free_after = simulate_free(run, best)
        nseg = sum(1 for s in prob.segs if s.run == i)
        run_fits.append(RunFit(run.name, run.source, len(run.pose), nseg, rms_before[i][0], rms_before[i][1],
                               rms_after[i][0], rms_after[i][1], pose_rms(run, free_before)[0],
                               pose_rms(run, free_after)[0], 1.0 / prob.w_pos[i], 1.0 / prob.w_head[i]))
        seg_before = [None] * len(run.pose)
        seg_after = [None] * len(run.pose)
        bounds_t = []
        for j, s in enumerate(prob.segs):
            if s.run == i:
                seg_before[s.a:s.c] = sims_before[j]
                seg_after[s.a:s.c] = sims_after[j]
                bounds_t.append(run.sample_times[s.a])
        traces.append({"name": run.name, "t": run.sample_times, "measured": run.pose,
                       "before": seg_before, "after": seg_after, "free_before": free_before,
                       "free_after": free_after, "segment_starts": bounds_t})
    all_values = {f.name: getattr(best, f.name) for f in fields(PlantParams)}
    return CalibrationResult(fitted, run_fits, corr, warnings, all_values, fixed, nfev,
                             time.perf_counter() - wall, res.message, traces)


# ----------------------------------------------------------------------------- output
def format_report(result):
    """The text ``mamr-cosim calibrate`` prints.

    Parameters
    ----------
    result : CalibrationResult

    Returns
    -------
    str
    """
    lines = ["fitted plant parameters (95 % interval):"]
    for p in result.parameters:
        rel = f"{100 * p.half_width / abs(p.value):.2g} %" if p.value else "-"
        lines.append(f"  {p.name:12s} = {p.value:.6g} +- {p.half_width:.2g} ({rel}; "
                     f"started at {p.initial:g})")
    lines.append("residual RMS per run (segment-wise fit; whole run simulated from its start):")
    for r in result.runs:
        lines.append(f"  {r.name}: {1e3 * r.rms_position:.2f} mm, {math.degrees(r.rms_heading):.3f} deg "
                     f"(before {1e3 * r.rms_position_before:.2f} mm, "
                     f"{math.degrees(r.rms_heading_before):.3f} deg); "
                     f"whole run {1e3 * r.free_rms_position:.1f} mm "
                     f"(before {1e3 * r.free_rms_position_before:.1f} mm); "
                     f"{r.samples} poses in {r.segments} segments")
    for w in result.warnings:
        lines.append(f"warning: {w}")
    lines.append(f"{result.nfev} model evaluations, {result.wall_time:.1f} s")
    return "\n".join(lines)


def plant_toml(result, sources=()):
    """A ``[plant]`` section with the fitted values (and the fixed ones not at their defaults).

    Parameters
    ----------
    result : CalibrationResult
    sources : sequence of str, optional
        What was fitted from (written as a comment).

    Returns
    -------
    str
        TOML text usable with ``--params``.
    """
    lines = ["# plant parameters fitted by mamr-cosim calibrate"]
    for s in sources:
        lines.append(f"# from {s}")
    lines.append("[plant]")
    for p in result.parameters:
        lines.append(f"{p.name} = {p.value!r}  # +- {p.half_width:.3g} (95 %), started at {p.initial!r}")
    for k, v in result.fixed.items():
        value = repr(v) if isinstance(v, str) else repr(float(v))
        lines.append(f"{k} = {value}  # not fitted")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- command line
def add_calibrate_parser(sub):
    """Register ``mamr-cosim calibrate`` on an argparse subparsers object.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        From ``parser.add_subparsers``.

    Returns
    -------
    argparse.ArgumentParser
    """
    ca = sub.add_parser("calibrate", help="fit plant parameters to logged runs (HIL run folders or CSV logs)",
                        description="Replay the logged commands through the plant model and fit the named "
                                    "parameters to the measured poses (docs/calibration.md).")
    ca.add_argument("runs", nargs="+", metavar="RUN",
                    help="run folder (trajectory.csv, system.json) or CSV log "
                    "with columns time,F_d,brake_1,brake_2,x,y,theta")
    ca.add_argument("--fit", required=True, metavar="NAME,NAME,...",
                    help="plant parameters to fit, e.g. mu_k,mu_s,I")
    ca.add_argument("--params", metavar="FILE.toml",
                    help="values of the other parameters ([plant] section) and "
                    "starting values of the fitted ones")
    ca.add_argument("--out", metavar="FILE.toml", help="write the fitted [plant] section here")
    ca.add_argument("--json", action="store_true", help="print the result as one JSON object")
    ca.add_argument("--segment", type=float, default=SEGMENT, metavar="S",
                    help="multiple-shooting segment length [s] (default %(default)s)")
    ca.add_argument("--lead", type=float, metavar="S",
                    help="poses were sampled this long before their logged "
                    "time (default: the HIL telemetry lead for HIL run folders, else 0)")
    ca.add_argument("--timing", default="auto", choices=["auto", "grid", "device"],
                    help="HIL run folders: the robot's clock from frames.log (device) or the master's "
                    "communication points (grid); auto takes device where the log allows (default)")
    ca.add_argument("--max-evals", type=int, metavar="N", help="most model evaluations per pass of the fit")
    ca.add_argument("--figure", metavar="FILE.png", help="where to draw the fit (default: next to --out, "
                    "else calibration.png in the first run folder)")
    ca.add_argument("--no-figure", action="store_true", help="do not draw the figure")
    ca.set_defaults(func=cmd_calibrate)
    return ca


def cmd_calibrate(args):
    """Run ``mamr-cosim calibrate`` (see :func:`add_calibrate_parser`); nothing is written on an error.

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    int
        Exit status 0.
    """
    if args.max_evals is not None and args.max_evals < 1:
        raise ConfigError(f"--max-evals must be 1 or more (got {args.max_evals})")
    if args.lead is not None and not (math.isfinite(args.lead) and args.lead >= 0):
        raise ConfigError(f"--lead must be zero or positive (got {args.lead})")
    fit = [n.strip() for n in args.fit.split(",") if n.strip()]
    known = set(plant_parameter_names())
    for n in fit:
        if n not in known:
            raise ConfigError(f"--fit: '{n}' is not a plant parameter; "
                              f"known: {', '.join(plant_parameter_names())}")
    params = read_params_file(args.params) if args.params else {}
    runs = [load_run(p, args.lead, args.timing) for p in args.runs]
    result = calibrate(runs, fit, params, segment=args.segment, max_nfev=args.max_evals)
    figure = None
    if not args.no_figure:
        figure = (Path(args.figure) if args.figure else Path(args.out).with_suffix(".png") if args.out
                  else (Path(args.runs[0]) if Path(args.runs[0]).is_dir() else Path(args.runs[0]).parent)
                  / "calibration.png")
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(plant_toml(result, [r.source for r in runs]))
    if figure is not None:
        from .calibrate_plots import plot_calibration
        plot_calibration(result, figure)
    if args.json:
        data = result.to_json()
        data["out"] = args.out
        data["figure"] = str(figure) if figure else None
        print(json.dumps(data), flush=True)
    else:
        print(format_report(result))
        if args.out:
            print(f"[plant] section written to {args.out}")
        if figure is not None:
            print(f"figure: {figure}")
    return 0
