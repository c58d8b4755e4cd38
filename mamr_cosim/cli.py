"""Command line: ``mamr-cosim run | scenarios | sweep | plot | verify | ...``.

Exit statuses: 0 done (``run``: every run parked; ``verify``: every case passed);
1 ``run``: a run did not park, ``verify``: a case failed; 2 bad input or a failed run,
said in one line on stderr (``MAMR_COSIM_DEBUG=1`` shows the traceback instead);
130 interrupted (Ctrl-C).  Only errors a user can cause become one line: a bug in
this package still ends in a traceback.
"""

import argparse
import json
import os
import sys
from pathlib import Path

# little at import (errors.py is two classes): a Ctrl-C during start-up must land in main()
from .errors import ConfigError, CosimError

EXIT_NOT_PARKED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
#: options whose value is a pose, which may start with a minus sign
POSE_OPTIONS = ("--start", "--target", "--via")


class CliError(Exception):
    """A user error to report in one line."""


def _parse_set(items):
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


def _settings(args):
    """Parameters by unit: the ``--params`` file (checked), then ``--set`` on top."""
    from .params_file import check_settings, load_params, merge_params

    base = load_params(args.params) if getattr(args, "params", None) else {}
    settings = merge_params(base, _parse_set(args.set))
    check_settings(settings)
    return settings


def _with_sensor(system, settings, args, fmu_dir):
    """The motion-capture sensor in the loop when asked for (``--sensor``) or configured (``[sensor]``)."""
    from .system import with_sensor

    spec = getattr(args, "sensor", None)
    if spec is None and "sensor" not in settings:
        return system
    spec = _slot(spec, fmu_dir, "MocapSensor")
    return with_sensor(system, spec, settings.get("sensor", {}))


def _slot(value, fmu_dir, name):
    """An FMU path (default: the built one) or ``model``."""
    if value is None:
        return fmu_dir / f"{name}.fmu"
    return Path(value) if value.endswith(".fmu") else value  # else 'model', a serial port or URL


def _stepping(args, system=None):
    """The stepping options given on the command line over ``system``'s (or the defaults)."""
    from .system import SystemDescription

    base = system if system is not None else SystemDescription(units={})
    return {"step": base.step if args.step is None else args.step,
            "coupling": base.coupling if args.coupling is None else args.coupling,
            "stop_time": base.stop_time if args.t_stop is None else args.t_stop}


def _summary_line(run, summary, run_dir):
    state = (f"parked after {summary['time_to_park']:.2f} s" if summary["parked"]
             else f"NOT parked within {summary['sim_time']:.1f} s")
    line = (f"{run.name}: {state}; position error {1000 * summary['position_error']:.1f} mm, "
            f"heading error {summary['heading_error_deg']:+.2f} deg, "
            f"{summary['brake_switches']} brake switches, wall {summary['wall_time']:.2f} s")
    if "replay_mismatches" in summary:
        line += f", {summary['replay_mismatches']} command mismatches with the log"
    return line + f"; record in {run_dir}"


def cmd_run(args):
    """Run the manoeuvres; exit status 1 when any did not park."""
    from .identify import cmd_run_schedule, is_schedule  # issue 13: open-loop identification runs
    if is_schedule(args.scenario):
        return cmd_run_schedule(args)
    from .api import iter_simulate
    from .fmu.build import ensure_fmus
    from .runner import tuning_warnings
    from .scenarios import DEFAULT_SCENARIO, custom_run, get_scenario
    from .system import SystemDescription

    settings = _settings(args)
    if args.system:
        system, runs, name = _ssp_system(args, settings)
    else:
        name = args.scenario or DEFAULT_SCENARIO
        runs = list(get_scenario(name).runs)
        fmu_dir = Path(args.fmu_dir)
        plant = _slot(args.plant, fmu_dir, "MamrPlant")
        if args.pose:              # the rig: commands over serial, pose from motion capture
            from .hil import plant_with_pose
            plant = plant_with_pose(args.plant or plant, args.pose)
        controller = _slot(args.controller, fmu_dir, "SmcController")
        if args.plant is None or args.controller is None or (args.sensor is None and "sensor" in settings):
            ensure_fmus(fmu_dir)
        system = SystemDescription(plant=plant, controller=controller,
                                   parameters={k: v for k, v in settings.items() if k != "sensor"},
                                   **_stepping(args))
        system = _with_sensor(system, settings, args, fmu_dir)
    if args.start or args.target or args.via:
        runs = [custom_run(runs[0], args.start, args.target, args.via)]
        name = "custom" if not args.scenario and not args.system else name
    if args.substep is not None:
        system = system.replace(plant_parameters={**system.plant_parameters, "substep": args.substep})
    for line in tuning_warnings(system):
        print(f"mamr-cosim: warning: {line}", file=sys.stderr)
    out_root = Path(args.out) if args.out else Path("runs") / name
    all_parked = True
    for sim in iter_simulate(runs, system, out_root, progress=not args.json):
        all_parked &= bool(sim.summary["parked"])
        if args.json:
            print(json.dumps(sim.summary), flush=True)
        else:
            print(_summary_line(sim.run, sim.summary, sim.out_dir), flush=True)
    return 0 if all_parked else EXIT_NOT_PARKED


def _ssp_system(args, settings):
    """The system and run of an SSP package, with the command line's options on top.

    The package is unpacked into the run folder (``OUT/RUN/fmus``), so the record names
    FMUs that stay.  Options the SSP run cannot honour are refused.
    """
    from .ssp import read_ssp

    for option, value in (("--plant", args.plant), ("--controller", args.controller), ("--pose", args.pose)):
        if value is not None:
            raise ConfigError(f"{option} cannot be combined with --system (the SSP package names its units)")
    system, run = read_ssp(args.system, None)
    name = args.scenario or run.name
    out_root = Path(args.out) if args.out else Path("runs") / name
    target = out_root / run.name / "fmus"
    system, run = read_ssp(args.system, target)
    unknown = set(settings) - set(system.units)
    if unknown:
        raise ConfigError(f"--set names unit {', '.join(sorted(unknown))}, which {args.system} does not have "
                          f"(units: {', '.join(system.units)})")
    parameters = {n: {**system.parameters.get(n, {}), **settings.get(n, {})} for n in system.units}
    return system.replace(parameters=parameters, **_stepping(args, system)), [run], name


def cmd_scenarios(args):
    from .scenarios import SCENARIOS

    for s in SCENARIOS.values():
        print(f"{s.name:6s} {s.title}")
        for r in s.runs:
            via = " -> ".join(f"[{x:g}, {y:g}, {d:g}]" for x, y, d, *_ in r.waypoints)
            print(f"{'':6s}   {r.name}: [{r.start[0]:g}, {r.start[1]:g}, {r.start[2]:g}] -> {via}")
    return 0


def cmd_sweep(args):
    from .sweep import RESULTS, load_sweep, read_results, run_sweep

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be 1 or more (got {args.workers})")
    sweep = load_sweep(args.sweep_file)
    if args.units:
        sweep.units = args.units
    if args.params:
        from .params_file import load_params

        sweep.parameters = load_params(args.params)
    out = Path(args.out)
    try:
        report = run_sweep(sweep, out, fmu_dir=args.fmu_dir, workers=args.workers, scheduler=args.scheduler,
                           resume=args.resume)
    except KeyboardInterrupt:
        print(f"mamr-cosim: interrupted; every finished manoeuvre is in {out / RESULTS}; "
              f"continue with --resume", file=sys.stderr)
        return 130
    if not args.no_plots and report.complete:
        from .sweep_plots import plot_sweep
        plot_sweep(out)
    rows = read_results(report.results)
    parked = sum(1 for r in rows if r["parked"])
    errors = sum(1 for r in rows if r["error"])
    faults = sum(1 for r in rows if r["fault"] not in ("", "none"))
    rate = f", {report.rate:.1f} manoeuvres/s on {report.workers} workers" if report.ran else ""
    print(f"{len(rows)} of {report.total} manoeuvres done ({report.ran} now{rate}): {parked} parked, "
          f"{faults} with a fault concluded, {errors} with an error; results in {report.results}"
          + ("" if args.no_plots else f", figures in {out / 'figures'}"), flush=True)
    return 0


def cmd_plot(args):
    from .plots import plot_run_dir

    written = plot_run_dir(Path(args.run_dir), Path(args.out) if args.out else None)
    for p in written:
        print(p)
    return 0


def cmd_verify(args):
    from .verify import cmd_verify as verify

    return verify(args, _settings(args))


def cmd_export_ssp(args):
    from .fmu.build import ensure_fmus
    from .scenarios import DEFAULT_SCENARIO, custom_run, get_scenario
    from .ssp import write_ssp
    from .system import SystemDescription

    scenario = get_scenario(args.scenario or DEFAULT_SCENARIO)
    run = scenario.runs[0]
    if args.start or args.target or args.via:
        run = custom_run(run, args.start, args.target, args.via)
    fmus = ensure_fmus(Path(args.fmu_dir))
    settings = _settings(args)
    system = SystemDescription(plant=fmus["MamrPlant"], controller=fmus["SmcController"],
                               parameters={k: v for k, v in settings.items() if k != "sensor"},
                               **_stepping(args))
    system = _with_sensor(system, settings, args, Path(args.fmu_dir))
    out = Path(args.out) if args.out else Path(f"{run.name}.ssp")
    print(write_ssp(out, run, system))
    return 0


def cmd_fmu_env(args):
    from .fmu.env import export_lines

    print("\n".join(export_lines()))
    return 0


def _parameter_options(parser):
    parser.add_argument("--params", metavar="FILE.toml",
                        help="parameter file: [plant], [controller], [sensor] sections (e.g. "
                             "params/rig.toml); --set wins over it; [sensor] puts the sensor in the loop")


def _stepping_options(parser):
    from .system import SystemDescription

    d = SystemDescription(units={})
    parser.add_argument("--step", type=float, help=f"communication step [s] (default {d.step:g})")
    parser.add_argument("--t-stop", type=float, help=f"time limit [s] (default {d.stop_time:g})")
    parser.add_argument("--coupling", choices=["gauss-seidel", "jacobi"], help=f"(default {d.coupling})")


def build_parser():
    from .fmu.build import DEFAULT_OUT

    parser = argparse.ArgumentParser(prog="mamr-cosim", description=(
        "Co-simulate sliding mode parking control of the MAMR through FMI 2.0 FMUs."))
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a parking scenario through the FMUs")
    run.add_argument("scenario", nargs="?", help="scenario name (default exp1; see 'mamr-cosim scenarios')")
    run.add_argument("--start", help="start pose x,y,deg (metres, degrees)")
    run.add_argument("--target", help="final pose x,y,deg[,fwd|back] (negative numbers as they are)")
    run.add_argument("--via", action="append", default=[],
                     help="intermediate pose x,y,deg[,fwd|back] (repeatable)")
    run.add_argument("--out", help="output folder (default runs/SCENARIO)")
    run.add_argument("--json", action="store_true", help="print one JSON summary per run on stdout")
    run.add_argument("--fmu-dir", default=str(DEFAULT_OUT),
                     help="where the FMUs are built (default %(default)s)")
    run.add_argument("--plant", help="plant unit: an .fmu path, 'model', a serial device path or "
                     "pyserial URL (the robot, e.g. the port virtual-robot prints), or replay:RUN/frames.log "
                     "(default: the built MamrPlant.fmu)")
    run.add_argument("--pose", metavar="URL", help="pose from motion capture for a --plant robot: "
                     "natnet://HOST[:PORT]?body=NAME_OR_ID[&...] (see docs/rig.md)")
    run.add_argument("--controller", help="controller unit: an .fmu path or 'model'")
    _stepping_options(run)
    run.add_argument("--substep", type=float, help="plant integration substep [s] (default 0.001)")
    _parameter_options(run)
    run.add_argument("--sensor", help="put a motion-capture sensor between the plant and the controller: "
                     "an .fmu or 'model' (default with a [sensor] section: the built MocapSensor.fmu)")
    run.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                     help="set an FMU parameter, e.g. plant.mu_k=0.5 (repeatable)")
    run.add_argument("--system", metavar="FILE.ssp",
                     help="run an SSP package (see export-ssp) instead of a scenario")
    run.set_defaults(func=cmd_run, defer_ctrl_c=True)

    sc = sub.add_parser("scenarios", help="list the named scenarios")
    sc.set_defaults(func=cmd_scenarios)

    sw = sub.add_parser("sweep", help="run a capture-volume / Monte Carlo sweep on Dask")
    sw.add_argument("sweep_file", help="sweep file (TOML; see docs/sweeps.md)")
    sw.add_argument("--out", required=True, help="output folder: results.csv, sweep.json, figures/")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per CPU)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running Dask scheduler")
    sw.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    sw.add_argument("--fmu-dir", default=str(DEFAULT_OUT),
                    help="where the FMUs are built; every worker must read it (default %(default)s)")
    sw.add_argument("--no-plots", action="store_true", help="do not write the figures")
    _parameter_options(sw)
    sw.add_argument("--units", choices=["fmu", "model"],
                    help="the FMUs, or the same model code in-process (default: the file's sweep.units)")
    sw.set_defaults(func=cmd_sweep)

    ex = sub.add_parser("export-ssp", help="write the closed loop of a scenario as an SSP package (.ssp)")
    ex.add_argument("scenario", nargs="?", help="scenario name (default exp1; its first run)")
    ex.add_argument("--out", help="the .ssp file to write (default RUN.ssp)")
    ex.add_argument("--start", help="start pose x,y,deg")
    ex.add_argument("--target", help="final pose x,y,deg[,fwd|back]")
    ex.add_argument("--via", action="append", default=[],
                    help="intermediate pose x,y,deg[,fwd|back] (repeatable)")
    ex.add_argument("--fmu-dir", default=str(DEFAULT_OUT),
                    help="where the FMUs are built (default %(default)s)")
    _stepping_options(ex)
    _parameter_options(ex)
    ex.add_argument("--sensor", help="put a motion-capture sensor in the loop (an .fmu)")
    ex.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set an FMU parameter in the parameter set (repeatable)")
    ex.set_defaults(func=cmd_export_ssp)

    fe = sub.add_parser("fmu-env", help="print the shell lines a non-Python FMI host needs to run the FMUs")
    fe.set_defaults(func=cmd_fmu_env)

    from .hil.cli import add_mocap_parsers, add_virtual_robot_parser
    add_virtual_robot_parser(sub)
    from .hil.pil_cli import add_pil_parser
    add_pil_parser(sub)
    add_mocap_parsers(sub)

    from .calibrate import add_calibrate_parser  # issue 13: calibration from logged runs
    add_calibrate_parser(sub)

    pl = sub.add_parser("plot", help="write PNG figures of a run folder")
    pl.add_argument("run_dir", help="folder with trajectory.csv, or a scenario folder of runs")
    pl.add_argument("--out", help="where to write the PNGs (default: next to each trajectory.csv)")
    pl.set_defaults(func=cmd_plot)

    ve = sub.add_parser("verify", help="run every named scenario and compare with the reference trajectories")
    ve.add_argument("--reference", default="tests/reference", metavar="DIR",
                    help="folder of the reference CSVs and manifest.json (default %(default)s)")
    ve.add_argument("--update", action="store_true", help="rewrite the references and say what changed")
    ve.add_argument("--junit", metavar="FILE", help="also write the results as JUnit XML")
    ve.add_argument("--fmu-dir", default=str(DEFAULT_OUT),
                    help="where the FMUs are built (default %(default)s)")
    _parameter_options(ve)
    ve.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set an FMU parameter for every run, e.g. controller.Kp=20 (repeatable)")
    ve.set_defaults(func=cmd_verify, defer_ctrl_c=True)
    return parser


def _join_pose_values(argv):
    """``--target -1,0.5,0`` -> ``--target=-1,0.5,0`` (argparse takes a leading minus for an option)."""
    out = []
    it = iter(argv)
    for item in it:
        if item in POSE_OPTIONS:
            value = next(it, None)
            out.append(item if value is None else f"{item}={value}")
        else:
            out.append(item)
    return out


def main(argv=None):
    debug = bool(os.environ.get("MAMR_COSIM_DEBUG"))
    try:
        return _main(argv, debug)
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"mamr-cosim: interrupted{_where_records_are()}", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv, debug):
    from .cosim import interrupt
    from .model import ParameterError

    try:
        args = build_parser().parse_args(_join_pose_values(sys.argv[1:] if argv is None else argv))
        if getattr(args, "defer_ctrl_c", False):
            with interrupt.deferred():
                return args.func(args)
        return args.func(args)
    except (ConfigError, CosimError, CliError, ParameterError, OSError) as exc:
        if debug:
            raise
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"mamr-cosim: error: {text}", file=sys.stderr)
        return EXIT_USAGE


def _where_records_are():
    from .runner import last_run_dir

    run_dir = last_run_dir()
    if run_dir is not None and (run_dir / "trajectory.csv").exists():
        return f"; what was computed is in {run_dir}"
    return ""


if __name__ == "__main__":
    sys.exit(main())
