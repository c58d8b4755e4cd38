"""Planning around fixed obstacles: planning time, and the predicted against the simulated clearance.

    python benchmarks/bench_obstacles.py [--n 200] [--simulate 40] [--seed 1]

A random obstacle course: starts and targets in a 5 m x 3 m floor (headings uniform, at
least 1.5 m apart), one obstacle on the straight start-target segment and 0-3 more anywhere
(circles of radius 0.1-0.4 m, boxes of 0.2-1.0 m sides at any heading); a draw whose start or
target footprint is within the clearance of an obstacle is drawn again.  Printed: how many
were planned, refused (with the reason), the planning time (median, p90, p99, max) and, for
the first ``--simulate`` planned cases, an in-process run (nominal robot, 10 ms) through the
via points: parked within 2 cm / 2 deg, the true clearance of the footprint along the
simulated path (every 10 ms step) against the planner's predicted clearance, how far the
simulated footprint reached outside the predicted swept footprint, and the time to park
against the same manoeuvre run without obstacles (no via points).
"""

import argparse
import math
import random
import statistics
import time

import shapely

from mamr_cosim.envelope import Manoeuvre, parks, simulate
from mamr_cosim.model.obstacles import Box, Circle, min_clearance
from mamr_cosim.planning.planner import DEFAULT_CLEARANCE, PlanningError, plan_route
from mamr_cosim.planning.swept import footprint_polygon, swept_geometry


def draw_case(rng, clearance=DEFAULT_CLEARANCE):
    """One random course: ``(start, target, obstacles)`` (radians)."""
    while True:
        start = (rng.uniform(0, 5), rng.uniform(0, 3), rng.uniform(-math.pi, math.pi))
        target = (rng.uniform(0, 5), rng.uniform(0, 3), rng.uniform(-math.pi, math.pi))
        if math.hypot(target[0] - start[0], target[1] - start[1]) < 1.5:
            continue
        obstacles = []
        for k in range(1 + rng.randint(0, 3)):
            if k == 0:
                f = rng.uniform(0.3, 0.7)
                x, y = start[0] + f * (target[0] - start[0]), start[1] + f * (target[1] - start[1])
            else:
                x, y = rng.uniform(-0.5, 5.5), rng.uniform(-0.5, 3.5)
            if rng.random() < 0.5:
                obstacles.append(Circle(x, y, rng.uniform(0.1, 0.4)))
            else:
                w, h = rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0)
                obstacles.append(Box(x, y, w, h, rng.uniform(-180, 180)))
        if all(min_clearance(q, obstacles) > clearance for q in (start, target)):
            return start, target, obstacles


def outside(path, swept):
    """Largest distance of the simulated footprint (corners, edge midpoints) outside ``swept``."""
    worst = 0.0
    for _, x, y, th in path:
        pts = list(footprint_polygon((x, y, th)).exterior.coords)[:4]
        pts += [((a[0] + b[0]) / 2, (a[1] + b[1]) / 2) for a, b in zip(pts, pts[1:] + pts[:1], strict=True)]
        worst = max(worst, max(swept.distance(shapely.Point(p)) for p in pts))
    return worst


def simulate_plan(start, plan, obstacles):
    """Run the plan in-process; returns (outcome, true min clearance, excess outside the sweep)."""
    wps = tuple((x, y, math.degrees(t), int(d)) for x, y, t, d in plan.waypoints)
    out = simulate(Manoeuvre(start=(start[0], start[1], math.degrees(start[2])), waypoints=wps,
                             stop_time=90.0), record=True)
    true = min(min_clearance((x, y, th), obstacles) for _, x, y, th in out["path"])
    return out, true, outside(out["path"], swept_geometry(plan.primitives))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--simulate", type=int, default=0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    times, cpu, refused, planned, vias = [], [], {}, [], []
    for _ in range(args.n):
        start, target, obstacles = draw_case(rng)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            plan = plan_route(start, target, obstacles)
            planned.append((start, target, obstacles, plan))
            vias.append(len(plan.via))
        except PlanningError as exc:
            reason = str(exc).split(" around ")[0].split(" deg) ")[-1] if "no route" in str(exc) else str(exc)
            refused[reason] = refused.get(reason, 0) + 1
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    times.sort()
    cpu.sort()
    q = lambda f, v=times: v[min(len(v) - 1, int(f * len(v)))]   # noqa: E731
    print(f"{args.n} cases: {len(planned)} planned (via points: {statistics.mean(vias):.2f} on average, "
          f"{sum(v == 0 for v in vias)} with none), refused {refused}")
    print(f"planning time [ms]: median {1e3 * statistics.median(times):.0f}, p90 {1e3 * q(0.9):.0f}, "
          f"p99 {1e3 * q(0.99):.0f}, max {1e3 * times[-1]:.0f} (wall clock); CPU: median "
          f"{1e3 * statistics.median(cpu):.0f}, p99 {1e3 * q(0.99, cpu):.0f}, max {1e3 * cpu[-1]:.0f}")
    if args.simulate:
        rows = []
        for start, target, obstacles, plan in planned[:args.simulate]:
            out, true, excess = simulate_plan(start, plan, obstacles)
            free = simulate(Manoeuvre(start=(start[0], start[1], math.degrees(start[2])),
                                      waypoints=((target[0], target[1], math.degrees(target[2]), 0),),
                                      stop_time=90.0))
            ratio = out["time_to_park"] / free["time_to_park"] if out["parked"] and free["parked"] else None
            rows.append((parks(out), plan.clearance, true, excess, out["time_to_park"], ratio))
        n = len(rows)
        print(f"simulated {n}: {sum(r[0] for r in rows)} parked within 2 cm / 2 deg, "
              f"{sum(r[2] <= 0 for r in rows)} collisions")
        gap = [r[1] - r[2] for r in rows]
        print(f"true min clearance: min {min(r[2] for r in rows):.4f} m; predicted - true: "
              f"max {max(gap):.4f} m, median {statistics.median(gap):.4f} m")
        print(f"footprint outside the predicted sweep: max {max(r[3] for r in rows):.4f} m, "
              f"median {statistics.median(r[3] for r in rows):.4f} m")
        ratios = sorted(r[5] for r in rows if r[5] is not None)
        print(f"time to park against the same manoeuvre without obstacles: median "
              f"{statistics.median(ratios):.2f}x, p90 {ratios[int(0.9 * len(ratios))]:.2f}x")
        for r in rows:
            if not r[0] or r[3] > 0.01:
                print("  ", r)


if __name__ == "__main__":
    main()
