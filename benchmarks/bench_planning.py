"""Planning time alone over the obstacle course's draws, one process, wall clock and CPU.

    python benchmarks/bench_planning.py [--sweep examples/obstacles.toml] [--draws N]

The course sweep (benchmarks/bench_course.py) times each plan inside a worker that shares the
machine with the other worker and with whatever else runs; this script plans the same draws
(every ``[[course]]`` set of the file with fixed obstacles, the same seeds, the same clearance,
around the fixed obstacles as ``planning.route.plan_manoeuvre`` plans) one after the other
in one process with nothing else of its own running, and prints the planning time's median,
p99 and maximum, wall clock (``time.perf_counter``) and CPU (``time.process_time``), and the
machine's load average before and after, so a reader can judge the wall-clock figures.
"""

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from mamr_cosim.course import draw
from mamr_cosim.errors import ConfigError
from mamr_cosim.planning.planner import plan_route
from mamr_cosim.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default=str(ROOT / "examples" / "obstacles.toml"))
    ap.add_argument("--draws", type=int, help="draws per set (default: the file's)")
    args = ap.parse_args(argv)
    sweep = load_sweep(args.sweep)
    load0 = os.getloadavg()[0]
    for s, spec in enumerate(sweep.course):
        wall, cpu, refused = [], [], 0
        n = spec.samples if args.draws is None else min(args.draws, spec.samples)
        for k in range(n):
            d = draw(spec, sweep.seed, s, k, sweep.clearance, sweep.stop_time)
            start = (d.start[0], d.start[1], math.radians(d.start[2]))
            target = (d.target[0], d.target[1], math.radians(d.target[2]), 0)
            obstacles = list(d.fixed)        # as the sweep plans: around the fixed ones only
            if not obstacles:
                continue
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                plan_route(start, target, obstacles, sweep.clearance)
            except ConfigError:
                refused += 1
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        if not wall:
            print(f"{spec.name}: no fixed obstacles, nothing to plan "
                  "(movers are yielded to, not planned around)")
            continue
        w, c = np.array(wall), np.array(cpu)
        print(f"{spec.name}: {len(w)} plans, {refused} refused; wall p50 {np.median(w):.3f} s, "
              f"p99 {np.percentile(w, 99):.3f} s, max {w.max():.3f} s; "
              f"CPU p50 {np.median(c):.3f} s, p99 {np.percentile(c, 99):.3f} s, max {c.max():.3f} s")
    print(f"load average {load0:.1f} before, {os.getloadavg()[0]:.1f} after (2 cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
