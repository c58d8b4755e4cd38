"""Command line: ``mamr-cosim run | scenarios | plot | verify``.

Errors a user can cause end in one line on stderr and exit status 2; set
``MAMR_COSIM_DEBUG=1`` to see the traceback instead.
"""

import argparse
import json
import os
import sys
from pathlib import Path

from .errors import ConfigError, CosimError

EXIT_USAGE = 2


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
    for unit in out:
        if unit not in ("plant", "controller"):
            raise ConfigError(f"--set names unknown unit '{unit}' (use plant or controller)")
    return out


def _slot(value, fmu_dir, name):
    """An FMU path (default: the built one) or ``model``."""
    if value is None:
        return fmu_dir / f"{name}.fmu"
    return Path(value) if value.endswith(".fmu") else value  # else 'model', a serial port or URL


def cmd_run(args):
    if args.system:
        return _run_system(args)
    from .identify import cmd_run_schedule, is_schedule  # issue 13: open-loop identification runs
    if is_schedule(args.scenario):
        return cmd_run_schedule(args)
    from .api import iter_simulate
    from .fmu_build import ensure_fmus
    from .runner import SystemDescription
    from .scenarios import DEFAULT_SCENARIO, custom_run, get_scenario

    name = args.scenario or DEFAULT_SCENARIO
    scenario = get_scenario(name)
    runs = list(scenario.runs)
    if args.start or args.target or args.via:
        runs = [custom_run(runs[0], args.start, args.target, args.via)]
        name = "custom" if not args.scenario else name
    settings = _parse_set(args.set)
    fmu_dir = Path(args.fmu_dir)
    plant = _slot(args.plant, fmu_dir, "MamrPlant")
    controller = _slot(args.controller, fmu_dir, "SmcController")
    if args.plant is None or args.controller is None:
        ensure_fmus(fmu_dir)
    plant_params = dict(settings.get("plant", {}))
    if args.substep is not None:
        plant_params["substep"] = args.substep
    system = SystemDescription(plant=plant, controller=controller, plant_parameters=plant_params,
                               controller_parameters=settings.get("controller", {}),
                               step=args.step, coupling=args.coupling, stop_time=args.t_stop)
    out_root = Path(args.out) if args.out else Path("runs") / name
    for sim in iter_simulate(runs, system, out_root, progress=not args.json):
        run, run_dir, summary = sim.run, sim.out_dir, sim.summary
        if args.json:
            print(json.dumps(summary), flush=True)
        else:
            state = (f"parked after {summary['time_to_park']:.2f} s" if summary["parked"]
                     else f"NOT parked within {summary['sim_time']:.1f} s")
            print(f"{run.name}: {state}; position error {1000 * summary['position_error']:.1f} mm, "
                  f"heading error {summary['heading_error_deg']:+.2f} deg, "
                  f"{summary['brake_switches']} brake switches, wall {summary['wall_time']:.2f} s; "
                  f"record in {run_dir}", flush=True)
    return 0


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
    out = Path(args.out)
    try:
        report = run_sweep(sweep, out, fmu_dir=args.fmu_dir, workers=args.workers, scheduler=args.scheduler,
                           resume=args.resume, plots=not args.no_plots)
    except KeyboardInterrupt:
        print(f"mamr-cosim: interrupted; every finished manoeuvre is in {out / RESULTS}; "
              f"continue with --resume", file=sys.stderr)
        return 130
    rows = read_results(report.results)
    parked = sum(1 for r in rows if r["parked"])
    errors = sum(1 for r in rows if r["error"])
    rate = f", {report.rate:.1f} manoeuvres/s on {report.workers} workers" if report.ran else ""
    print(f"{len(rows)} of {report.total} manoeuvres done ({report.ran} now{rate}): {parked} parked, "
          f"{errors} with an error; results in {report.results}"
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

    return verify(args, _parse_set(args.set))


def _run_system(args):
    import tempfile

    from .runner import run_scenario
    from .ssp import read_ssp

    with tempfile.TemporaryDirectory(prefix="mamr_ssp_") as tmp:
        system, run = read_ssp(args.system, tmp)
        run_dir = Path(args.out) if args.out else Path("runs") / run.name
        summary, _ = run_scenario(run, system, run_dir, progress=not args.json)
    if args.json:
        print(json.dumps(summary), flush=True)
    else:
        state = (f"parked after {summary['time_to_park']:.2f} s" if summary["parked"]
                 else f"NOT parked within {summary['sim_time']:.1f} s")
        print(f"{run.name} ({args.system}, {system.coupling}): {state}; position error "
              f"{1000 * summary['position_error']:.1f} mm; record in {run_dir}", flush=True)
    return 0


def cmd_export_ssp(args):
    from .fmu_build import ensure_fmus
    from .runner import SystemDescription
    from .scenarios import DEFAULT_SCENARIO, custom_run, get_scenario
    from .ssp import write_ssp

    scenario = get_scenario(args.scenario or DEFAULT_SCENARIO)
    run = scenario.runs[0]
    if args.start or args.target or args.via:
        run = custom_run(run, args.start, args.target, args.via)
    fmus = ensure_fmus(Path(args.fmu_dir))
    settings = _parse_set(args.set)
    system = SystemDescription(plant=fmus["MamrPlant"], controller=fmus["SmcController"],
                               plant_parameters=settings.get("plant", {}),
                               controller_parameters=settings.get("controller", {}),
                               step=args.step, coupling=args.coupling, stop_time=args.t_stop)
    out = Path(args.out) if args.out else Path(f"{run.name}.ssp")
    print(write_ssp(out, run, system))
    return 0


def cmd_fmu_env(args):
    from .fmu_env import export_lines

    print("\n".join(export_lines()))
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="mamr-cosim", description=(
        "Co-simulate sliding mode parking control of the MAMR through FMI 2.0 FMUs."))
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a parking scenario through the FMUs")
    run.add_argument("scenario", nargs="?", help="scenario name (default exp1; see 'mamr-cosim scenarios')")
    run.add_argument("--start", help="start pose x,y,deg (metres, degrees)")
    run.add_argument("--target", help="final pose x,y,deg")
    run.add_argument("--via", action="append", default=[], help="intermediate pose x,y,deg (repeatable)")
    run.add_argument("--out", help="output folder (default runs/SCENARIO)")
    run.add_argument("--json", action="store_true", help="print one JSON summary per run on stdout")
    run.add_argument("--fmu-dir", default="build/fmus", help="where the FMUs are built (default %(default)s)")
    run.add_argument("--plant", help="plant unit: an .fmu path, 'model', a serial device path or "
                     "pyserial URL (the robot, e.g. the port virtual-robot prints), or replay:RUN/frames.log "
                     "(default: the built MamrPlant.fmu)")
    run.add_argument("--controller", help="controller unit: an .fmu path or 'model'")
    run.add_argument("--step", type=float, default=0.01, help="communication step [s] (default %(default)s)")
    run.add_argument("--substep", type=float, help="plant integration substep [s] (default 0.001)")
    run.add_argument("--t-stop", type=float, default=60.0, help="time limit [s] (default %(default)s)")
    run.add_argument("--coupling", default="gauss-seidel", choices=["gauss-seidel", "jacobi"])
    run.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                     help="set an FMU parameter, e.g. plant.mu_k=0.5 (repeatable)")
    run.add_argument("--system", metavar="FILE.ssp",
                     help="run an SSP package (see export-ssp) instead of a scenario")
    run.set_defaults(func=cmd_run)

    sc = sub.add_parser("scenarios", help="list the named scenarios")
    sc.set_defaults(func=cmd_scenarios)

    sw = sub.add_parser("sweep", help="run a capture-volume / Monte Carlo sweep on Dask")
    sw.add_argument("sweep_file", help="sweep file (TOML; see docs/sweeps.md)")
    sw.add_argument("--out", required=True, help="output folder: results.csv, sweep.json, figures/")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per CPU)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running Dask scheduler")
    sw.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    sw.add_argument("--fmu-dir", default="build/fmus",
                    help="where the FMUs are built; every worker must read it (default %(default)s)")
    sw.add_argument("--no-plots", action="store_true", help="do not write the figures")
    sw.set_defaults(func=cmd_sweep)

    ex = sub.add_parser("export-ssp", help="write the closed loop of a scenario as an SSP package (.ssp)")
    ex.add_argument("scenario", nargs="?", help="scenario name (default exp1; its first run)")
    ex.add_argument("--out", help="the .ssp file to write (default RUN.ssp)")
    ex.add_argument("--start", help="start pose x,y,deg")
    ex.add_argument("--target", help="final pose x,y,deg")
    ex.add_argument("--via", action="append", default=[], help="intermediate pose x,y,deg (repeatable)")
    ex.add_argument("--fmu-dir", default="build/fmus", help="where the FMUs are built (default %(default)s)")
    ex.add_argument("--step", type=float, default=0.01, help="communication step [s] (default %(default)s)")
    ex.add_argument("--t-stop", type=float, default=60.0, help="time limit [s] (default %(default)s)")
    ex.add_argument("--coupling", default="gauss-seidel", choices=["gauss-seidel", "jacobi"])
    ex.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set an FMU parameter in the parameter set (repeatable)")
    ex.set_defaults(func=cmd_export_ssp)

    fe = sub.add_parser("fmu-env", help="print the shell lines a non-Python FMI host needs to run the FMUs")
    fe.set_defaults(func=cmd_fmu_env)

    from .hil.cli import add_virtual_robot_parser
    add_virtual_robot_parser(sub)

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
    ve.add_argument("--fmu-dir", default="build/fmus", help="where the FMUs are built (default %(default)s)")
    ve.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set an FMU parameter for every run, e.g. controller.Kp=20 (repeatable)")
    ve.set_defaults(func=cmd_verify)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("mamr-cosim: interrupted; what was computed is on disk", file=sys.stderr)
        return 130
    except (ConfigError, CosimError, CliError, OSError, ValueError) as exc:
        if os.environ.get("MAMR_COSIM_DEBUG"):
            raise
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"mamr-cosim: error: {text}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
