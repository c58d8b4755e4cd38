"""``mamr-cosim plot``: PNG figures of a run folder."""

from pathlib import Path


def add_parser(sub):
    """The ``plot`` subcommand."""
    pl = sub.add_parser("plot", help="write PNG figures of a run folder")
    pl.add_argument("run_dir", help="folder with trajectory.csv, or a scenario folder of runs")
    pl.add_argument("--out", help="where to write the PNGs (default: next to each trajectory.csv)")
    pl.set_defaults(func=cmd_plot)


def cmd_plot(args):
    """Write the figures and print their paths."""
    from ..plots import plot_run_dir

    written = plot_run_dir(Path(args.run_dir), Path(args.out) if args.out else None)
    for p in written:
        print(p)
    return 0
