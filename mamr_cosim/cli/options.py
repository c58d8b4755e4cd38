"""Options several commands share: ``--set``, ``--params``, the stepping, the unit slots, the sensor."""

from pathlib import Path

from ..defaults import COUPLING, COUPLINGS, STEP, STOP_TIME
from ..errors import ConfigError


def parse_set(items):
    """``unit.name=value`` items -> {unit: {name: value}} (numbers where they parse)."""
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        unit, dot, name = key.partition(".")
        if not sep or not dot or not unit or not name:
            raise ConfigError(f"--set '{item}' must look like unit.parameter=value, e.g. plant.mu_k=0.5")
        try:
            parsed = float(value)
        except ValueError:
            parsed = value
        out.setdefault(unit, {})[name] = parsed
    return out


def settings(args):
    """Parameters by unit: the ``--params`` file (checked), then ``--set`` on top."""
    from ..params_file import check_settings, load_params, merge_params

    base = load_params(args.params) if getattr(args, "params", None) else {}
    merged = merge_params(base, parse_set(args.set))
    check_settings(merged)
    return merged


def refuse_busy_port(spec):
    """Refuse at once a serial port another run or program holds (before any unit is loaded).

    The plant unit's claim of the port when it starts stays the binding one; this is the early
    look that lets a second run on a busy robot fail in well under a second.

    Parameters
    ----------
    spec : str or None
        The plant's unit spec (``--plant``).

    Raises
    ------
    ConfigError
        :class:`~mamr_cosim.hil.port_lock.PortInUse`, naming the port and its holder.
    """
    from ..parking.unit_spec import unit_kind

    if spec is None or unit_kind(str(spec)) != "serial":
        return
    from ..hil.port_lock import check_port

    check_port(str(spec))


def slot(value, fmu_dir, name):
    """An FMU path (default: the built one ``name``.fmu in ``fmu_dir``) or another unit spec as given."""
    from ..parking.unit_spec import unit_kind

    if value is None:
        return fmu_dir / f"{name}.fmu"
    return Path(value) if unit_kind(value) == "fmu" else value  # else 'model', a serial port or URL


def with_sensor(system, values, args, fmu_dir):
    """The motion-capture sensor in the loop when asked for (``--sensor``) or configured (``[sensor]``)."""
    from ..parking.system import with_sensor as add_sensor

    spec = getattr(args, "sensor", None)
    if spec is None and "sensor" not in values:
        return system
    return add_sensor(system, slot(spec, fmu_dir, "MocapSensor"), values.get("sensor", {}))


def stepping(args, system=None):
    """The stepping options given on the command line over ``system``'s (or the defaults)."""
    return {"step": (system.step if system else STEP) if args.step is None else args.step,
            "coupling": (system.coupling if system else COUPLING) if args.coupling is None else args.coupling,
            "stop_time": (system.stop_time if system else STOP_TIME) if args.t_stop is None else args.t_stop}


def add_substep_option(parser):
    """``--substep``; its default is the plant's own (:class:`~mamr_cosim.model.PlantParams`)."""
    from ..model import PlantParams

    parser.add_argument("--substep", type=positive_seconds,
                        help=f"plant integration substep [s] (default {PlantParams().substep:g})")


def add_parameter_options(parser):
    """``--params FILE.toml``."""
    parser.add_argument("--params", metavar="FILE.toml",
                        help="parameter file: [plant], [controller], [sensor] sections (e.g. "
                             "params/rig.toml); --set wins over it; [sensor] puts the sensor in the loop")


def positive_seconds(text):
    """An argparse type: a finite time above zero [s] (``--step``, ``--t-stop``, ``--substep``)."""
    import argparse
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a time above 0 s (got {text})")
    return value


def add_stepping_options(parser):
    """``--step``, ``--t-stop``, ``--coupling``."""
    parser.add_argument("--step", type=positive_seconds, help=f"communication step [s] (default {STEP:g})")
    parser.add_argument("--t-stop", type=positive_seconds, help=f"time limit [s] (default {STOP_TIME:g})")
    parser.add_argument("--coupling", choices=list(COUPLINGS), help=f"(default {COUPLING})")


def add_fmu_dir_option(parser, what="where the FMUs are built"):
    """``--fmu-dir`` (default None: the per-user cache, :func:`~mamr_cosim.fmu.build.default_fmu_dir`)."""
    parser.add_argument("--fmu-dir", default=None, metavar="DIR",
                        help=f"{what} (default: the per-user cache, $MAMR_COSIM_CACHE or "
                             "$XDG_CACHE_HOME/mamr-cosim or ~/.cache/mamr-cosim, under fmus/MODEL_HASH)")


def add_pose_options(parser, start="start pose x,y,deg (metres, degrees)",
                     target="final pose x,y,deg[,fwd|back] (negative numbers as they are)"):
    """``--start``, ``--target``, ``--via``."""
    parser.add_argument("--start", help=start)
    parser.add_argument("--target", help=target)
    parser.add_argument("--via", action="append", default=[],
                        help="intermediate pose x,y,deg[,fwd|back] (repeatable)")


def add_obstacle_options(parser):
    """``--obstacle SPEC`` (repeatable) and ``--clearance M``.

    The planner (numpy, shapely, scipy) is not imported here: every command builds this
    parser, and only a run among obstacles plans.  ``--clearance`` left out is None, the
    planner's ``DEFAULT_CLEARANCE`` when :func:`with_obstacles` plans.
    """
    parser.add_argument("--obstacle", action="append", default=[], metavar="SPEC",
                        help="an obstacle on the floor: circle:X,Y,R or box:X,Y,W,H,DEG, moving with "
                             "@VX,VY (repeatable); via points around the fixed ones are planned before "
                             "the robot moves (see docs/obstacles.md)")
    parser.add_argument("--obstacle-path", action="append", default=[], metavar="NAME=FILE.csv",
                        help="a moving obstacle following the path of FILE.csv (columns t,x,y,theta: "
                             "s, m, m, rad; linear, held after the last row), NAME[:circle:R|:box:W,H] "
                             "(default circle:0.2); the controller sees its pose and velocity only "
                             "(repeatable)")
    parser.add_argument("--clearance", type=float, default=None, metavar="M",
                        help="clearance the planned route keeps from the fixed obstacles [m] "
                             "(default: the planner's DEFAULT_CLEARANCE, see docs/obstacles.md)")


def with_obstacles(runs, args, values):
    """The runs with the planner's via points around ``--obstacle`` (as they are without any).

    ``--obstacle-path`` movers come after the ``--obstacle`` ones, under their own names.
    """
    if not getattr(args, "obstacle", None) and not getattr(args, "obstacle_path", None):
        return runs
    from ..parking.obstacle_path import parse_obstacle_path
    from ..planning.planner import DEFAULT_CLEARANCE
    from ..planning.route import obstacles_of, plan_manoeuvre

    obstacles = obstacles_of(args.obstacle) + tuple(parse_obstacle_path(t) for t in args.obstacle_path)
    names = [o.name for o in obstacles]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"obstacle name {', '.join(twice)} given twice")
    clearance = DEFAULT_CLEARANCE if args.clearance is None else args.clearance
    return [plan_manoeuvre(r, obstacles, clearance, values.get("controller"))[0] for r in runs]
