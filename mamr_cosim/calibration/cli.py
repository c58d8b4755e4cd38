"""``mamr-cosim calibrate``: its arguments and the command (read the runs, fit, write, draw, report)."""

import json
import math
from pathlib import Path

from ..errors import ConfigError
from .fit import calibrate
from .parameters import fittable_names, read_params_file
from .report import format_report
from .run_folder import load_run
from .shooting import SEGMENT
from .toml_writer import plant_toml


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
    ca.add_argument("--quiet", action="store_true", help="no progress lines on stderr (by default one "
                    "every 2 s of the fit: evaluations, cost, parameters)")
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
    known = set(fittable_names())
    for n in fit:
        if n not in known:
            raise ConfigError(f"--fit: '{n}' is not a plant parameter; "
                              f"known: {', '.join(fittable_names())}")
    params = read_params_file(args.params) if args.params else {}
    runs = [load_run(p, args.lead, args.timing) for p in args.runs]
    from .progress import FitProgress

    progress = None if args.quiet else FitProgress()
    result = calibrate(runs, fit, params, segment=args.segment, max_nfev=args.max_evals, progress=progress)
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
        from .plots import plot_calibration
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
