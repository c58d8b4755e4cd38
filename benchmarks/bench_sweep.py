"""Sweep throughput on Dask with 1 and 2 workers, and the per-manoeuvre overhead.

Runs the same sweep on a LocalCluster of one worker and of two, alternating
(1, 2, 2, 1, 1, 2, ...) so that load from other processes falls on both alike,
and prints manoeuvres per second, the speed-up and the scaling efficiency
(speed-up / workers).  The overhead comes from the rows themselves: every row
carries ``setup_time`` (instantiating the FMUs, or resetting them) and
``run_time`` (the stepping loop), and the all-in overhead of a worker is the
share of its wall time not spent stepping (reset, Dask scheduling, transfer).

    python benchmarks/bench_sweep.py [--manoeuvres 96] [--repeats 3]

Targets (issue 5): 2 workers >= 1.8 x one; overhead <= 10 % of the run time.

Then the same sweep on 2 workers with ``units = "model"`` (the model code in-process, no
FMI) alternating with the FMUs, and both throughputs side by side (issue 9).
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SWEEP = """
[sweep]
seed = 11
samples = {samples}
stop_time = 30.0
[start]
x = {{min = -1.0, max = 0.5, n = 4}}
y = [-1.0, 0.0, 1.0]
deg = [0.0, 60.0]
[plant]
mu_k = {{uniform = [0.5, 0.8]}}
mu_s = 0.9
"""


def trial(n_workers, sweep, fmu_dir, out, units="fmu"):
    from dask.distributed import Client, LocalCluster

    from mamr_cosim.sweep import read_results, run_sweep

    sweep.units = units
    load = os.getloadavg()[0]
    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        client.wait_for_workers(n_workers)
        report = run_sweep(sweep, out, fmu_dir=fmu_dir, client=client, progress=False)
    rows = read_results(out / "results.csv")
    assert len(rows) == len(sweep) and not any(r["error"] for r in rows), "benchmark sweep had errors"
    run = sum(r["run_time"] for r in rows)
    return {"workers": n_workers, "rate": report.rate, "elapsed": report.wall_time, "load": load,
            "busy": run / (n_workers * report.wall_time),
            "start": [r["setup_time"] for r in rows if r["setup"] == "start"],
            "reset": [r["setup_time"] for r in rows if r["setup"] == "reset"],
            "run": [r["run_time"] for r in rows], "cpu": [r["cpu_time"] for r in rows]}


def main(argv=None):
    from mamr_cosim.fmu.build import ensure_fmus
    from mamr_cosim.sweep import parse_sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--manoeuvres", type=int, default=96, help="manoeuvres per trial (multiple of 24)")
    ap.add_argument("--repeats", type=int, default=3, help="trials per worker count")
    ap.add_argument("--fmu-dir", default=None, help="where the FMUs are (default: the per-user cache)")
    args = ap.parse_args(argv)
    ensure_fmus(args.fmu_dir)
    sweep = parse_sweep(SWEEP.format(samples=max(1, args.manoeuvres // 24)))
    print(f"{len(sweep)} manoeuvres per trial, {args.repeats} trials per worker count, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the start", flush=True)
    results = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for n in ((1, 2) if i % 2 == 0 else (2, 1)):
                r = trial(n, sweep, args.fmu_dir, Path(tmp) / f"t{i}w{n}")
                results[n].append(r)
                wall, cpu = statistics.mean(r["run"]), statistics.mean(r["cpu"])
                print(f"  trial {i + 1}, {n} worker{'s' if n > 1 else ' '}: {r['rate']:6.2f} manoeuvres/s "
                      f"({r['elapsed']:.2f} s); busy stepping {100 * r['busy']:.1f} % of the time; one run "
                      f"{1e3 * wall:.0f} ms wall for {1e3 * cpu:.0f} ms CPU; load avg {r['load']:.2f}",
                      flush=True)
    rate = {n: statistics.median(t["rate"] for t in ts) for n, ts in results.items()}
    speedup = rate[2] / rate[1]
    paired = [b["rate"] / a["rate"] for a, b in zip(results[1], results[2], strict=True)]
    every = [t for ts in results.values() for t in ts]
    run = statistics.mean(x for t in every for x in t["run"])
    reset = statistics.mean(x for t in every for x in t["reset"])
    start = statistics.mean(x for t in every for x in t["start"])
    busy = {n: statistics.median(t["busy"] for t in ts) for n, ts in results.items()}
    print()
    print(f"throughput, 1 worker : {rate[1]:6.2f} manoeuvres/s (median of {args.repeats})")
    print(f"throughput, 2 workers: {rate[2]:6.2f} manoeuvres/s (median of {args.repeats})")
    pairs = ", ".join(f"{p:.2f}" for p in paired)
    print(f"speed-up 2 vs 1      : {speedup:.2f} x (per paired trial: {pairs})"
          f"  -> scaling efficiency {100 * speedup / 2:.0f} %   [target >= 1.8 x: "
          f"{'met' if speedup >= 1.8 else 'NOT met'}]")
    print(f"per manoeuvre        : run (stepping) {1e3 * run:.1f} ms, reset {1e3 * reset:.2f} ms "
          f"= {100 * reset / run:.1f} % of the run; instantiate (once per worker process) "
          f"{1e3 * start:.0f} ms = {start / run:.1f} runs")
    for n in (1, 2):
        print(f"all-in overhead, {n} worker{'s' if n > 1 else ' '}: {100 * (1 - busy[n]) / busy[n]:.1f} % "
              f"of the run time (worker wall time not spent stepping: reset, instantiate, Dask, transfer)")
    for n in (1, 2):
        wall = statistics.mean(x for t in results[n] for x in t["run"])
        cpu = statistics.mean(x for t in results[n] for x in t["cpu"])
        print(f"CPU share, {n} worker{'s' if n > 1 else ' '}: a run took {1e3 * wall:.0f} ms wall for "
              f"{1e3 * cpu:.0f} ms of CPU: each worker had {100 * cpu / wall:.0f} % of a core")
    worst = max((1 - b) / b for b in busy.values())
    print(f"overhead target <= 10 %: reset alone {'met' if reset / run <= 0.1 else 'NOT met'}, "
          f"all-in {'met' if worst <= 0.1 else 'NOT met'}")
    kinds = {"fmu": [], "model": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for units in (("fmu", "model") if i % 2 == 0 else ("model", "fmu")):
                kinds[units].append(trial(2, sweep, args.fmu_dir, Path(tmp) / f"u{i}{units}", units)["rate"])
    fmu, model = statistics.median(kinds["fmu"]), statistics.median(kinds["model"])
    print(f"2 workers, units = fmu  : {fmu:6.2f} manoeuvres/s; units = model: {model:6.2f} manoeuvres/s "
          f"({model / fmu:.2f} x; median of {args.repeats} alternating trials each)")
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    code = main()
    print(f"(benchmark took {time.perf_counter() - t0:.0f} s)")
    sys.exit(code)
