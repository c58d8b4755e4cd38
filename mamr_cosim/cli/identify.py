"""``mamr-cosim identify``: play the identification schedule open loop through the plant slot.

The schedule (:class:`~mamr_cosim.parking.schedule_unit.ScheduleControllerUnit`) fills the
controller slot; the run ends when it has played (a stop condition on its ``done`` output,
``stopped_by`` ``"schedule played"``) and leaves a run folder for ``mamr-cosim calibrate``.
``mamr-cosim run identify`` is the same command.
"""

import json
import math
from pathlib import Path

from ..errors import ConfigError
from ..model.params import PLANT
from . import options

#: the run's ``stopped_by`` once the schedule has played


def add_parser(sub):
    """The ``identify`` subcommand."""
    p = sub.add_parser("identify", help="play the identification schedule open loop on a robot "
                       "(or any plant slot) and write a run folder to calibrate from")
    p.add_argument("--plant", help="plant unit: a serial device path or pyserial URL (the robot), an .fmu "
                   "path or 'model' (default: the built MamrPlant.fmu)")
    p.add_argument("--schedule", default="identify", help="the command schedule (default %(default)s)")
    p.add_argument("--start", help="start pose x,y,deg (metres, degrees; default 0,0,0)")
    p.add_argument("--out", help="output folder (default runs/SCHEDULE)")
    p.add_argument("--json", action="store_true", help="print the JSON summary on stdout")
    options.add_fmu_dir_option(p)
    options.add_stepping_options(p)
    options.add_substep_option(p)
    p.add_argument("--set", action="append", default=[], metavar="plant.NAME=VALUE",
                   help="set a plant parameter, e.g. plant.watchdog=1.0 (repeatable)")
    p.set_defaults(func=cmd_identify, defer_ctrl_c=True)


def _plant_slot(value, fmu_dir):
    from ..fmu.build import ensure_fmus, fmu_dir_or_default

    if value is None:
        return ensure_fmus(fmu_dir)["MamrPlant"]
    return options.slot(value, fmu_dir_or_default(fmu_dir), "MamrPlant")


def _plant_settings(items):
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        unit, _, name = key.partition(".")
        if not sep or unit != "plant" or not name:
            raise ConfigError(f"--set '{item}': a schedule run takes only plant.NAME=VALUE")
        try:
            out[name] = float(value)
        except ValueError:
            raise ConfigError(f"--set '{item}': {value!r} is not a number") from None
    return out


def cmd_identify(args):
    """Play the schedule through the plant slot, write the run folder.

    Parameters
    ----------
    args : argparse.Namespace
        ``identify``'s arguments, or ``run``'s with the schedule as the scenario (``run identify``).

    Returns
    -------
    int
        Exit status 0.
    """
    from ..cosim.manipulators import StopWhen
    from ..defaults import COUPLING, STEP, STOP_TIME
    from ..parking.manoeuvre import Manoeuvre, parse_pose
    from ..parking.run import execute
    from ..parking.schedule_unit import SCHEDULE_DONE, SCHEDULE_PLAYED, ScheduleControllerUnit, get_schedule
    from ..parking.system import SystemDescription

    options.refuse_busy_port(args.plant)
    name = getattr(args, "schedule", None) or args.scenario
    if getattr(args, "controller", None) is not None:
        raise ConfigError(f"'{name}' plays its own command schedule in the controller slot; "
                          "--controller does not apply")
    if getattr(args, "target", None) or getattr(args, "via", None):
        raise ConfigError(f"'{name}' is open loop: --target and --via do not apply")
    schedule = get_schedule(name)
    start = parse_pose(args.start, "--start") if args.start else (0.0, 0.0, 0.0)
    run = Manoeuvre(name, start, (tuple(start) + (0,),))
    plant_params = _plant_settings(args.set)
    if args.substep is not None:
        plant_params[PLANT.substep.name] = args.substep
    step = STEP if args.step is None else args.step
    t_stop = STOP_TIME if args.t_stop is None else args.t_stop
    system = SystemDescription(plant=_plant_slot(args.plant, args.fmu_dir),
                               controller=ScheduleControllerUnit(schedule), plant_parameters=plant_params,
                               step=step, coupling=args.coupling or COUPLING,
                               stop_time=min(t_stop, schedule.duration + step), stop_when=None)
    out_root = Path(args.out) if args.out else Path("runs") / name
    run_dir = out_root / run.name
    outcome, _ = execute(run, system, run_dir, progress=not args.json,
                         manipulators=[StopWhen(SCHEDULE_DONE, SCHEDULE_PLAYED)])
    summary = outcome.as_summary()
    if args.json:
        print(json.dumps(summary), flush=True)
    else:
        state = (f"schedule played ({schedule.duration:.1f} s)" if outcome.stopped_by == SCHEDULE_PLAYED
                 else f"schedule stopped at {outcome.sim_time:.1f} s of {schedule.duration:.1f} s")
        moved = math.hypot(outcome.final_pose[0] - start[0], outcome.final_pose[1] - start[1])
        print(f"{run.name}: {state}; ended {1000 * moved:.0f} mm from the start, "
              f"wall {outcome.wall_time:.2f} s; "
              f"record in {run_dir}; calibrate with 'mamr-cosim calibrate {run_dir} --fit ...'", flush=True)
    return 0
