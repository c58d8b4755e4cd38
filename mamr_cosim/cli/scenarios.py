"""``mamr-cosim scenarios``: list the named scenarios and their runs."""


def add_parser(sub):
    """The ``scenarios`` subcommand."""
    sc = sub.add_parser("scenarios", help="list the named scenarios")
    sc.set_defaults(func=cmd_scenarios)


def cmd_scenarios(args):
    """Print every scenario, its runs, their start and waypoints."""
    from ..model.schedule import SCHEDULES
    from ..parking.scenarios import SCENARIOS

    for s in SCENARIOS.values():
        print(f"{s.name:6s} {s.title}")
        for r in s.runs:
            via = " -> ".join(f"[{x:g}, {y:g}, {d:g}]" for x, y, d, *_ in r.waypoints)
            print(f"{'':6s}   {r.name}: [{r.start[0]:g}, {r.start[1]:g}, {r.start[2]:g}] -> {via}")
    for name in SCHEDULES:
        print(f"{name:6s} the identification schedule played open loop (mamr-cosim run {name}, "
              f"or mamr-cosim {name}; see docs/calibration.md)")
    return 0
