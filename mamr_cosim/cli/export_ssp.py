"""``mamr-cosim export-ssp``: the closed loop of a scenario as an SSP package."""

from pathlib import Path

from . import options


def add_parser(sub):
    """The ``export-ssp`` subcommand."""
    ex = sub.add_parser("export-ssp", help="write the closed loop of a scenario as an SSP package (.ssp)")
    ex.add_argument("scenario", nargs="?", help="scenario name (default exp1; its first run)")
    ex.add_argument("--out", help="the .ssp file to write (default RUN.ssp)")
    options.add_pose_options(ex, start="start pose x,y,deg", target="final pose x,y,deg[,fwd|back]")
    options.add_fmu_dir_option(ex)
    options.add_stepping_options(ex)
    options.add_parameter_options(ex)
    ex.add_argument("--sensor", help="put a motion-capture sensor in the loop (an .fmu)")
    ex.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set an FMU parameter in the parameter set (repeatable)")
    ex.set_defaults(func=cmd_export_ssp)


def cmd_export_ssp(args):
    """Write the package and print its path."""
    from ..fmu.build import ensure_fmus, fmu_dir_or_default
    from ..parking.manoeuvre import custom_run
    from ..parking.scenarios import DEFAULT_SCENARIO, get_scenario
    from ..parking.system import SystemDescription
    from ..ssp import write_ssp

    scenario = get_scenario(args.scenario or DEFAULT_SCENARIO)
    run = scenario.runs[0]
    if args.start or args.target or args.via:
        run = custom_run(run, args.start, args.target, args.via)
    fmu_dir = fmu_dir_or_default(args.fmu_dir)
    fmus = ensure_fmus(fmu_dir)
    values = options.settings(args)
    system = SystemDescription(plant=fmus["MamrPlant"], controller=fmus["SmcController"],
                               parameters={k: v for k, v in values.items() if k != "sensor"},
                               **options.stepping(args))
    system = options.with_sensor(system, values, args, fmu_dir)
    out = Path(args.out) if args.out else Path(f"{run.name}.ssp")
    print(write_ssp(out, run, system))
    return 0
