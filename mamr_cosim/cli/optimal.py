"""``mamr-cosim optimal``: how far from the fastest possible park is the SMC (docs/optimal.md)."""

import json
import sys
from pathlib import Path

from ..errors import ConfigError
from . import options

#: what ``--json`` leaves out of a result: the schedule's rows and the three paths
_BULKY = ("schedule_rows", "lower_path", "schedule_path", "smc_path")


def add_parser(sub):
    """The ``optimal`` subcommand."""
    op = sub.add_parser(
        "optimal", help="the minimum-time parking bound, a realised schedule and the SMC's time "
                        "for a manoeuvre",
        description="Solve the time-optimal parking problem of the plant model (CasADi with IPOPT, the "
                    "optional extra [optimal]): a lower bound that no controller can beat, a binary-brake "
                    "schedule realised on the exact plant, and the SMC's own time on the same manoeuvre.")
    op.add_argument("scenario", nargs="?", help="scenario name (default exp1; see 'mamr-cosim scenarios')")
    options.add_pose_options(op)
    options.add_parameter_options(op)
    op.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                    help="set a parameter (plant.* shape the problem, controller.* the SMC's run); "
                         "repeatable")
    op.add_argument("--step", type=float, default=None,
                    help="communication step: the schedule's grid and the SMC's step [s] (default 0.01)")
    op.add_argument("--intervals", type=int, default=40, help="shooting intervals per leg (default 40)")
    op.add_argument("--obstacle", action="append", default=[], metavar="SPEC",
                    help="a fixed obstacle circle:X,Y,R or box:X,Y,W,H,DEG (repeatable): the footprint "
                         "keeps out of it at every node of both problems, the SMC runs through the "
                         "planner's via points around it (docs/optimal.md)")
    op.add_argument("--clearance", type=float, default=None, metavar="M",
                    help="clearance the schedule and the planner keep from the obstacles [m] (default "
                         "0.05; the lower bound keeps none)")
    op.add_argument("--json", action="store_true", help="print one JSON object per run on stdout")
    op.add_argument("--out", help="write optimal.json, schedule.csv and optimal.png there (DIR/RUN for "
                                  "a scenario of several runs)")
    op.set_defaults(func=cmd_optimal)


def _runs(args):
    from ..parking.manoeuvre import custom_run
    from ..parking.scenarios import DEFAULT_SCENARIO, get_scenario

    name = args.scenario or DEFAULT_SCENARIO
    runs = list(get_scenario(name).runs)
    if args.start or args.target or args.via:
        runs = [custom_run(runs[0], args.start, args.target, args.via)]
    return runs


def _plant_params(values):
    from ..model import ParameterError, PlantParams

    try:
        return PlantParams(**values.get("plant", {}))
    except (ParameterError, TypeError) as exc:
        raise ConfigError(f"[plant]: {exc}") from None


def _line(run, r):
    smc = "did not park" if r["T_smc"] is None else f"{r['T_smc']:.2f} s (x{r['ratio_smc']:.2f})"
    parked = "parks" if r["schedule_parked"] else "MISSES"
    clear = ""
    if "schedule_min_clearance" in r:
        clear = f", clearance {r['schedule_min_clearance']:.3f} m"
        smc += f", clearance {r['smc_min_clearance']:.3f} m"
    return (f"{run.name}: lower bound {r['T_lower']:.2f} s; schedule {r['T_schedule']:.2f} s "
            f"(x{r['ratio_schedule']:.2f}, {parked}: {1000 * r['schedule_position_error']:.1f} mm, "
            f"{r['schedule_heading_error_deg']:+.2f} deg{clear}); SMC {smc}; solver {r['solver_time']:.1f} s")


def cmd_optimal(args):
    """Solve each run of the scenario (or the free manoeuvre); exit status 0."""
    from ..optimal.benchmark import optimal_benchmark, write_outputs
    from ..optimal.problem import require_casadi

    if args.clearance is not None and not args.clearance >= 0:
        raise ConfigError(f"--clearance must be zero or positive (got {args.clearance})")
    if args.intervals < 4:
        raise ConfigError(f"--intervals must be at least 4 (got {args.intervals})")
    if args.step is not None and not args.step > 0:
        raise ConfigError(f"--step must be positive (got {args.step})")
    require_casadi()
    obstacles = ()
    if args.obstacle:
        from ..optimal.obstacles import check_fixed
        from ..planning.route import obstacles_of
        obstacles = check_fixed(obstacles_of(args.obstacle))
    values = options.settings(args)
    plant = _plant_params(values)
    runs = _runs(args)
    for run in runs:
        print(f"{run.name}: solving ...", file=sys.stderr, flush=True)
        waypoints = [tuple(w) for w in run.waypoints]
        result = optimal_benchmark(run.start, waypoints[-1], via=waypoints[:-1], plant_params=plant,
                                   step=args.step if args.step is not None else 0.01,
                                   controller=values.get("controller") or None, n_intervals=args.intervals,
                                   obstacles=obstacles, clearance=args.clearance)
        if args.out:
            out = Path(args.out) / run.name if len(runs) > 1 else Path(args.out)
            write_outputs(result, out)
            from ..optimal.plot import plot_optimal

            plot_optimal(result, out / "optimal.png", target=waypoints[-1])
        if args.json:
            print(json.dumps({"name": run.name, **{k: v for k, v in result.items() if k not in _BULKY}}),
                  flush=True)
        else:
            print(_line(run, result), flush=True)
    return 0
