"""``mamr-cosim sweep``: a capture-volume / Monte Carlo sweep on Dask."""

import sys
from pathlib import Path

from ..errors import ConfigError
from . import options


def add_parser(sub):
    """The ``sweep`` subcommand."""
    sw = sub.add_parser("sweep", help="run a capture-volume / Monte Carlo sweep on Dask")
    sw.add_argument("sweep_file", help="sweep file (TOML; see docs/sweeps.md)")
    sw.add_argument("--out", required=True, help="output folder: results.csv, sweep.json, figures/")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per CPU)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running Dask scheduler")
    sw.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    options.add_fmu_dir_option(sw, "where the FMUs are built; every worker must read it")
    sw.add_argument("--no-plots", action="store_true", help="do not write the figures")
    options.add_parameter_options(sw)
    sw.add_argument("--units", choices=["fmu", "model"],
                    help="the FMUs, or the same model code in-process (default: the file's sweep.units)")
    sw.set_defaults(func=cmd_sweep)


def cmd_sweep(args):
    """Run the sweep, write the figures, print one line of counts (and a course's report)."""
    from ..sweep import RESULTS, load_sweep, read_results, run_sweep

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be 1 or more (got {args.workers})")
    sweep = load_sweep(args.sweep_file)
    if args.units:
        sweep.units = args.units
    if args.params:
        from ..params_file import load_params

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
        from ..sweep_plots import plot_sweep
        plot_sweep(out)
    rows = read_results(report.results)
    parked = sum(1 for r in rows if r["parked"])
    errors = sum(1 for r in rows if r["error"])
    faults = sum(1 for r in rows if r["fault"] not in ("", "none"))
    workers = f"{report.workers} worker{'' if report.workers == 1 else 's'}"
    rate = f", {report.rate:.1f} manoeuvres/s on {workers}" if report.ran else ""
    print(f"{len(rows)} of {report.total} manoeuvres done ({report.ran} now{rate}): {parked} parked, "
          f"{faults} with a fault concluded, {errors} with an error; results in {report.results}"
          + ("" if args.no_plots else f", figures in {out / 'figures'}"), flush=True)
    if sweep.course and report.complete:    # the obstacle course: its draws paired, issue 21's verdicts
        from ..course_report import format_report, write_report

        print(format_report(write_report(out, rows)), flush=True)
        print(f"course report in {out / 'course.csv'} and {out / 'course.json'}", flush=True)
    return 0
