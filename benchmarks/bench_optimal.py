"""Time-optimal benchmark table: the lower bound, the realised schedule and the SMC (issue 22).

Over the nine paper runs and ``--draws`` seeded envelope draws (mamr_cosim.envelope
.sample_envelope: per-wheel friction, mass, start distance up to 10 m and any headings,
gains, step, brake delays; the sensor's latency and noise are left out so that the SMC
and the schedule run on the same plant) prints one row per manoeuvre: T_lower,
T_schedule, T_SMC, T_SMC / T_lower, T_schedule / T_lower, the schedule's final error and
the solver wall time, then the medians, and writes the rows as JSON lines.

    python benchmarks/bench_optimal.py [--draws 50] [--seed 12] [--out bench_optimal.jsonl] [--workers 2]
    python benchmarks/bench_optimal.py --markdown --out bench_optimal.jsonl   # the table of docs/optimal.md

Must (issue 22): every row T_lower <= T_schedule and T_lower <= T_SMC; median solver time
<= 30 s; the schedule parks within 2 cm / 2 deg.
"""

import argparse
import json
import multiprocessing
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mamr_cosim.envelope import paper_runs, sample_envelope  # noqa: E402
from mamr_cosim.errors import OptimalError  # noqa: E402
from mamr_cosim.model import ControllerParams, PlantParams  # noqa: E402
from mamr_cosim.optimal.benchmark import PATHS, optimal_benchmark  # noqa: E402


def cases(draws, seed):
    """(name, Manoeuvre) for the nine paper runs and the envelope draws."""
    out = list(paper_runs().items())
    for i, man in enumerate(sample_envelope(draws, seed=seed)):
        out.append((f"draw{i:02d}", man))
    return out


def run_case(name, man):
    """One row of the table."""
    plant = dict(man.plant)
    plant.setdefault("brake_delay_on", man.brake_delay_on)
    plant.setdefault("brake_delay_off", man.brake_delay_off)
    base = ControllerParams()
    ctrl = {k: v for k, v in man.controller.items() if getattr(base, k) != v}
    target = man.waypoints[-1]
    t0 = time.perf_counter()
    try:
        r = optimal_benchmark(man.start, target, via=man.waypoints[:-1], plant_params=PlantParams(**plant),
                              step=man.step, controller=ctrl, stop_time=120.0)
    except OptimalError as exc:
        return {"name": name, "error": str(exc), "wall": time.perf_counter() - t0}
    row = {k: v for k, v in r.items() if k not in PATHS + ("plant_params",)}
    row.update(name=name, wall=time.perf_counter() - t0)
    return row


def _run_pair(pair):
    return run_case(*pair)


def fmt(v, spec=".2f"):
    return "-" if v is None else format(v, spec)


def markdown(rows):
    """Print rows as the Markdown table of docs/optimal.md and the summary lines under it."""
    print("| run | T_lower [s] | T_schedule [s] | T_SMC [s] | T_SMC / T_lower | T_schedule / T_lower | "
          "schedule error [mm, deg] | corrections | solver wall / CPU [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['name']} | error: {r['error']} | | | | | | | |")
            continue
        print(f"| {r['name']} | {r['T_lower']:.2f} | {r['T_schedule']:.2f} | {fmt(r['T_smc'])} | "
              f"{fmt(r['ratio_smc'])} | {r['ratio_schedule']:.2f} | "
              f"{1000 * r['schedule_position_error']:.1f}, {r['schedule_heading_error_deg']:.2f} | "
              f"{r['corrections']} | {r['solver_time']:.1f} / {r['solver_cpu_time']:.1f} |")
    ok = [r for r in rows if "error" not in r]
    paper = [r for r in ok if not r["name"].startswith("draw")]
    draws = [r for r in ok if r["name"].startswith("draw")]

    def med(rs, key):
        vals = [r[key] for r in rs if r.get(key) is not None]
        return statistics.median(vals) if vals else float("nan")

    print(f"\nrows {len(rows)}, solved {len(ok)}; "
          f"T_lower <= T_schedule {sum(r['T_lower'] <= r['T_schedule'] for r in ok)}; "
          f"T_lower <= T_SMC {sum(r['T_smc'] is not None and r['T_lower'] <= r['T_smc'] for r in ok)} "
          f"(SMC parked {sum(r['T_smc'] is not None for r in ok)}); schedule parks (2 cm / 2 deg) "
          f"{sum(r['schedule_parked'] for r in ok)}; schedule faster than the SMC "
          f"{sum(r['T_smc'] is not None and r['T_schedule'] < r['T_smc'] for r in ok)}")
    for label, rs in (("all", ok), ("paper", paper), ("draws", draws)):
        smc = [r["ratio_smc"] for r in rs if r["ratio_smc"] is not None]
        print(f"{label}: median T_SMC/T_lower {med(rs, 'ratio_smc'):.2f} "
              f"(range {min(smc):.2f}-{max(smc):.2f}), "
              f"median T_schedule/T_lower {med(rs, 'ratio_schedule'):.2f}, solver median "
              f"{med(rs, 'solver_time'):.1f} s wall (max {max(r['solver_time'] for r in rs):.1f}), "
              f"{med(rs, 'solver_cpu_time'):.1f} s CPU (max {max(r['solver_cpu_time'] for r in rs):.1f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=50)
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--out", default="bench_optimal.jsonl")
    ap.add_argument("--workers", type=int, default=1, help="processes (at most 2 on the shared machine)")
    ap.add_argument("--markdown", action="store_true",
                    help="print the rows of --out (written before) as the Markdown table of docs/optimal.md")
    args = ap.parse_args(argv)
    if args.markdown:
        markdown([json.loads(line) for line in open(args.out)])
        return
    rows = []
    head = (f"{'run':<18} {'T_lower':>7} {'T_sched':>7} {'T_SMC':>7} {'SMC/lb':>6} {'sch/lb':>6} "
            f"{'err mm':>6} {'err deg':>7} {'corr':>4} {'solver s':>8} {'cpu s':>6}")
    print(head, flush=True)
    with open(args.out, "w") as fh:
        todo = cases(args.draws, args.seed)
        if args.workers > 1:
            pool = multiprocessing.Pool(min(args.workers, 2))
            results = pool.imap(_run_pair, todo)
        else:
            results = map(_run_pair, todo)
        for (name, _), row in zip(todo, results, strict=True):
            rows.append(row)
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            if "error" in row:
                print(f"{name:<18} error: {row['error']}", flush=True)
                continue
            print(f"{name:<18} {row['T_lower']:7.2f} {row['T_schedule']:7.2f} {fmt(row['T_smc']):>7} "
                  f"{fmt(row['ratio_smc']):>6} {row['ratio_schedule']:6.2f} "
                  f"{1000 * row['schedule_position_error']:6.1f} {row['schedule_heading_error_deg']:7.2f} "
                  f"{row['corrections']:4d} {row['solver_time']:8.1f} {row['solver_cpu_time']:6.1f}",
                  flush=True)
    ok = [r for r in rows if "error" not in r]
    smc = [r["ratio_smc"] for r in ok if r["ratio_smc"] is not None]
    print(f"\n{len(ok)} of {len(rows)} solved; schedule parks (2 cm / 2 deg) in "
          f"{sum(r['schedule_parked'] for r in ok)}; T_lower <= T_schedule in "
          f"{sum(r['T_lower'] <= r['T_schedule'] for r in ok)}; T_lower <= T_SMC in "
          f"{sum(r['T_lower'] <= r['T_smc'] for r in ok if r['T_smc'] is not None)} of "
          f"{sum(r['T_smc'] is not None for r in ok)} SMC parks")
    if ok:
        print(f"median T_SMC/T_lower {statistics.median(smc) if smc else float('nan'):.2f}, "
              f"median T_schedule/T_lower {statistics.median(r['ratio_schedule'] for r in ok):.2f}, "
              f"median solver time {statistics.median(r['solver_time'] for r in ok):.1f} s wall "
              f"(max {max(r['solver_time'] for r in ok):.1f} s), "
              f"{statistics.median(r['solver_cpu_time'] for r in ok):.1f} s CPU "
              f"(max {max(r['solver_cpu_time'] for r in ok):.1f} s)")


if __name__ == "__main__":
    main()
