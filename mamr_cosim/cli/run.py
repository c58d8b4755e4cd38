"""``mamr-cosim run``: the named scenarios (or a free manoeuvre, or an SSP package) through the loop.

One run goes from here to the parking layer's run function
(:func:`mamr_cosim.parking.run.execute`), which steps the co-simulation core, and back.
"""

import dataclasses
import json
import math
import sys
from pathlib import Path

from ..errors import ConfigError
from ..model.params import PLANT
from . import options

#: exit status when a run did not park
EXIT_NOT_PARKED = 1


def add_parser(sub):
    """The ``run`` subcommand."""
    run = sub.add_parser("run", help="run a parking scenario through the FMUs")
    run.add_argument("scenario", nargs="?", help="scenario name (default exp1; see 'mamr-cosim scenarios'); "
                     "'identify' is 'mamr-cosim identify'")
    options.add_pose_options(run)
    options.add_obstacle_options(run)
    run.add_argument("--out", help="output folder (default runs/SCENARIO; a run with --start, --target, "
                     "--via or --obstacle: a new runs/NAME/NAME-N each time)")
    run.add_argument("--json", action="store_true", help="print one JSON summary per run on stdout")
    options.add_fmu_dir_option(run)
    run.add_argument("--plant", help="plant unit: an .fmu path, 'model', a serial device path or "
                     "pyserial URL (the robot, e.g. the port virtual-robot prints), replay:RUN/frames.log, "
                     "or pil (the firmware in simavr with the rig emulator); default: the built "
                     "MamrPlant.fmu")
    run.add_argument("--pose", metavar="URL", help="pose from motion capture for a --plant robot: "
                     "natnet://HOST[:PORT]?body=NAME_OR_ID[&...] (see docs/rig.md)")
    run.add_argument("--controller", help="controller unit: an .fmu path, 'model', or schedule:FILE (a "
                     "command schedule CSV, e.g. from 'mamr-cosim optimal', played open loop)")
    options.add_stepping_options(run)
    options.add_substep_option(run)
    options.add_parameter_options(run)
    run.add_argument("--sensor", help="put a motion-capture sensor between the plant and the controller: "
                     "an .fmu or 'model' (default with a [sensor] section: the built MocapSensor.fmu)")
    run.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                     help="set an FMU parameter, e.g. plant.mu_k=0.5 (repeatable)")
    run.add_argument("--system", metavar="FILE.ssp",
                     help="run an SSP package (see export-ssp) instead of a scenario")
    run.set_defaults(func=cmd_run, defer_ctrl_c=True)


def run_state(summary):
    """How the run ended, as the summary line says it: parked, or why not; and the fault concluded.

    ``"parked after 9.90 s"``; ``"NOT parked within 2.0 s (time limit)"``; ``"NOT parked:
    stopped by drive fault at 5.49 s"``; then ``", fault drive_off detected at 5.42 s"`` when
    the controller concluded one (``fault``, ``fault_time``).
    """
    stopped_by = summary.get("stopped_by")
    if summary["parked"]:
        state = f"parked after {summary['time_to_park']:.2f} s"
    elif stopped_by in (None, "time limit"):
        state = f"NOT parked within {summary['sim_time']:.1f} s (time limit)"
    else:
        state = f"NOT parked: stopped by {stopped_by} at {summary['sim_time']:.2f} s"
    fault = summary.get("fault")
    if fault and fault != "none":
        when = summary.get("fault_time")
        state += f", fault {fault} detected" + (f" at {when:.2f} s" if when is not None else "")
    return state


#: a position error beyond this [m] is no position: the run never got a pose of the robot
NO_POSE_M = 1e3


def pose_errors(summary):
    """``"position error 4.9 mm, heading error +0.52 deg"``, or ``"no pose of the robot"``.

    A position error that is not a number, or more than :data:`NO_POSE_M` off (a pose
    source's placeholder), is no measurement and printed as none.
    """

    err = summary.get("position_error")
    if not isinstance(err, (int, float)) or not math.isfinite(err) or abs(err) > NO_POSE_M:
        return "no pose of the robot (position and heading error unknown)"
    return f"position error {1000 * err:.1f} mm, heading error {summary['heading_error_deg']:+.2f} deg"


def summary_line(run, summary, run_dir):
    """The line ``run`` prints for one finished run: how it ended (:func:`run_state`) and its errors."""
    line = (f"{run.name}: {run_state(summary)}; {pose_errors(summary)}, "
            f"{summary['brake_switches']} brake switch{'' if summary['brake_switches'] == 1 else 'es'}, "
            f"wall {summary['wall_time']:.2f} s")
    if summary.get("min_clearance") is not None:      # a run among obstacles
        line += f", min clearance {1000 * summary['min_clearance']:.1f} mm"
    if "replay_mismatches" in summary:
        line += f", {summary['replay_mismatches']} command mismatches with the log"
    return line + f"; record in {run_dir}"


def _controller_schedule(system, spec):
    """``--controller schedule:FILE`` plays a schedule open loop: it ends when played, not parked."""
    from ..parking.schedule_unit import load_schedule_file, schedule_system
    from ..parking.unit_spec import SCHEDULE_PREFIX, unit_kind

    if spec is None or unit_kind(spec) != "schedule":
        return system, []
    return schedule_system(system, load_schedule_file(spec[len(SCHEDULE_PREFIX):]))


def _scenario_system(args, values):
    """The system of a named scenario's runs from the command line's unit slots and settings."""
    from ..fmu.build import ensure_fmus, fmu_dir_or_default
    from ..parking.system import SystemDescription

    fmu_dir = fmu_dir_or_default(args.fmu_dir)
    plant = options.slot(args.plant, fmu_dir, "MamrPlant")
    if args.pose:              # the rig: commands over serial, pose from motion capture
        from ..hil import plant_with_pose
        plant = plant_with_pose(args.plant or plant, args.pose)
    controller = options.slot(args.controller, fmu_dir, "SmcController")
    if args.plant is None or args.controller is None or (args.sensor is None and "sensor" in values):
        ensure_fmus(fmu_dir)
    system = SystemDescription(plant=plant, controller=controller,
                               parameters={k: v for k, v in values.items() if k != "sensor"},
                               **options.stepping(args))
    source = getattr(plant, "pose_source", None) if args.pose else None
    if getattr(source, "obstacle_shapes", None):     # natnet://...&obstacles=: the bodies are tracked movers
        from ..parking.movers import with_movers
        system = with_movers(system, source.obstacle_shapes, source.obstacle_source())
    return options.with_sensor(system, values, args, fmu_dir)


def _ssp_system(args, values):
    """The system and run of an SSP package, with the command line's options on top.

    The package is unpacked into the run folder (``OUT/RUN/fmus``), so the record names
    FMUs that stay.  Options the SSP run cannot honour are refused.
    """
    from ..ssp import read_ssp

    for option, value in (("--plant", args.plant), ("--controller", args.controller), ("--pose", args.pose)):
        if value is not None:
            raise ConfigError(f"{option} cannot be combined with --system (the SSP package names its units)")
    system, run = read_ssp(args.system, None)
    if args.scenario and args.scenario != run.name:
        raise ConfigError(f"{args.system} holds the run '{run.name}', not scenario '{args.scenario}': "
                          "--system runs its package's run; leave the scenario name out")
    name = run.name
    out_root = Path(args.out) if args.out else Path("runs") / name
    target = out_root / run.name / "fmus"
    system, run = read_ssp(args.system, target)
    unknown = set(values) - set(system.units)
    if unknown:
        raise ConfigError(f"--set names unit {', '.join(sorted(unknown))}, which {args.system} does not have "
                          f"(units: {', '.join(system.units)})")
    parameters = {n: {**system.parameters.get(n, {}), **values.get(n, {})} for n in system.units}
    return system.replace(parameters=parameters, **options.stepping(args, system)), [run], name


def cmd_run(args):
    """Run the manoeuvres; exit status 1 when any did not park."""
    from ..parking.manoeuvre import custom_run
    from ..parking.run import execute, tuning_warnings
    from ..parking.run_folder import claim_numbered, release_if_empty
    from ..parking.scenarios import DEFAULT_SCENARIO, get_scenario
    from ..parking.schedule_unit import is_schedule

    options.refuse_busy_port(args.plant)
    if is_schedule(args.scenario):     # 'run identify': the same as 'mamr-cosim identify'
        from .identify import cmd_identify
        return cmd_identify(args)
    values = options.settings(args)
    if args.system:
        system, runs, name = _ssp_system(args, values)
    else:
        name = args.scenario or DEFAULT_SCENARIO
        runs = list(get_scenario(name).runs)
        system = _scenario_system(args, values)
    if args.start or args.target or args.via:
        # a free manoeuvre: named after the scenario it changes ('run exp1 --start ...' is
        # run exp1 from another start), 'custom' when no scenario was named
        run = custom_run(runs[0], args.start, args.target, args.via)
        if args.scenario or args.system:
            run = dataclasses.replace(run, name=name)
        runs = [run]
        name = name if args.scenario or args.system else "custom"
    runs = options.with_obstacles(runs, args, values)
    if args.substep is not None:
        substep = {PLANT.substep.name: args.substep}
        system = system.replace(plant_parameters={**system.plant_parameters, **substep})
    for line in tuning_warnings(system):
        print(f"mamr-cosim: warning: {line}", file=sys.stderr)
    system, manipulators = _controller_schedule(system, args.controller)
    out_root = Path(args.out) if args.out else Path("runs") / name
    # without --out, a task the command line made gets a new numbered folder (parking/run_folder.py)
    numbered = not args.out and bool(args.start or args.target or args.via or getattr(args, "obstacle", None))
    all_parked = True
    for run in runs:
        run_dir = claim_numbered(out_root, run.name) if numbered else out_root / run.name
        try:
            outcome, _ = execute(run, system, run_dir, progress=not args.json, manipulators=manipulators)
        except BaseException:
            if numbered:
                release_if_empty(run_dir)
            raise
        summary = outcome.as_summary()
        all_parked &= bool(summary["parked"])
        if args.json:
            print(json.dumps(summary), flush=True)
        else:
            print(summary_line(run, summary, run_dir), flush=True)
    return 0 if all_parked else EXIT_NOT_PARKED
