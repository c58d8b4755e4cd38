"""The obstacle course of issue 21: run it (or read a finished one) and print its must-show table.

    python benchmarks/bench_course.py [--sweep examples/obstacles.toml] [--out runs/course]
                                      [--workers 2] [--fixed N] [--movers N]
    python benchmarks/bench_course.py --results runs/course      # only the report

Runs the sweep file's ``[[course]]`` sets on a local cluster (in-process units, as the file
says), each draw with its paired run without obstacles, writes ``course.csv`` and
``course.json`` next to ``results.csv`` and prints, per set and overall: draws, parked
within 2 cm / 2 deg, refused at planning, stopped with a reason, collisions (the robot's),
collisions while at rest (a mover's), the rest; planning time (median, p99, max, wall clock
of the worker); the time to park against the same manoeuvre without obstacles (median,
p90); the smallest executed clearance; then issue 21's checks.  ``--fixed`` and ``--movers``
run fewer draws of the two sets (the file's first and second ``[[course]]``) for a quick look.
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from mamr_cosim.course_report import format_report, write_report
from mamr_cosim.sweep import load_sweep, read_results, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default=str(ROOT / "examples" / "obstacles.toml"))
    ap.add_argument("--out", default="runs/course")
    ap.add_argument("--results", help="a finished course sweep's folder: report it, run nothing")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--fixed", type=int, help="draws of the first set (default: the file's)")
    ap.add_argument("--movers", type=int, help="draws of the second set (default: the file's)")
    args = ap.parse_args(argv)
    if args.results:
        out = Path(args.results)
    else:
        sweep = load_sweep(args.sweep)
        sets = list(sweep.course)
        for i, n in ((0, args.fixed), (1, args.movers)):
            if n is not None and i < len(sets):
                sets[i] = dataclasses.replace(sets[i], samples=n)
        sweep.course = tuple(sets)
        out = Path(args.out)
        t0 = time.perf_counter()
        report = run_sweep(sweep, out, workers=args.workers, resume=True)
        print(f"{report.total} rows ({report.ran} run now in {time.perf_counter() - t0:.0f} s on "
              f"{report.workers} workers, {report.errors} errors)", file=sys.stderr)
    summary = write_report(out, read_results(out / "results.csv"))
    print(format_report(summary))
    return 0 if summary["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
