"""The model's two builds side by side: the Python sources and the Cython build of ``mamr-cosim compile``.

    python benchmarks/bench_builds.py [--rounds 5] [--sweep-rounds 2] [--sweep examples/robustness.toml]

Compiles the model first when it is not compiled (both sets: in-process and the FMUs'), builds
the FMUs twice (with and without the compiled modules), then alternates the builds round by
round so that both see the same machine load, each round in a fresh process
(``MAMR_COSIM_COMPILED=0`` for the Python one):

- exp1 in-process: microseconds per 10 ms communication step (median of the round's runs);
- exp1 through the two FMUs: microseconds per step and the real-time factor;
- the sweep with ``--units model`` on 2 workers: manoeuvres per second (wall time of the
  whole command).

Prints every round, then the medians and the ratios Python / compiled, and checks that both
builds gave the same outcomes (exp1's summaries, the sweep's rows by id).
"""

import argparse
import csv
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: one round of exp1 in one process: in-process runs and FMU runs alternating
ROUND = r"""
import json, sys
from pathlib import Path
from mamr_cosim import compiled
from mamr_cosim.parking.run import run_scenario
from mamr_cosim.parking.scenarios import SCENARIOS
from mamr_cosim.parking.system import SystemDescription

fmus, out, runs = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
systems = {"inproc": SystemDescription(plant="model", controller="model"),
           "fmu": SystemDescription(plant=fmus / "MamrPlant.fmu", controller=fmus / "SmcController.fmu")}
run = SCENARIOS["exp1"].runs[0]
walls = {k: [] for k in systems}
for _ in range(runs):
    for name, system in systems.items():
        summary, result = run_scenario(run, system, out / name)
        walls[name].append(result.wall_time)
steps = round(summary["sim_time"] / 0.01)
keep = ("parked", "position_error", "heading_error_deg", "time_to_park", "final_x", "final_y")
print(json.dumps({"build": compiled.active(), "steps": steps, "sim_time": summary["sim_time"],
                  "wall": {k: sorted(v)[len(v) // 2] for k, v in walls.items()},
                  "outcome": {k: summary[k] for k in keep if k in summary}}))
"""
#: results columns that are timings or the worker, not outcomes
NOT_OUTCOMES = {"setup", "setup_time", "run_time", "cpu_time", "worker", "wall_time"}


def _env(build):
    return dict(os.environ, MAMR_COSIM_COMPILED="1" if build == "compiled" else "0",
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _build_fmus(tmp):
    """The FMUs of both builds (each FMU carries its model build inside)."""
    out = {}
    for build in ("python", "compiled"):
        folder = tmp / f"fmus-{build}"
        code = f"from mamr_cosim.fmu.build import build_all; build_all({str(folder)!r})"
        subprocess.run([sys.executable, "-c", code], env=_env(build), check=True)
        out[build] = folder
    return out


def _exp1_round(build, fmus, tmp, runs):
    run = subprocess.run([sys.executable, "-c", ROUND, str(fmus), str(tmp / f"exp1-{build}"), str(runs)],
                         env=_env(build), capture_output=True, text=True, check=True)
    result = json.loads(run.stdout.strip().splitlines()[-1])
    if result["build"] != build:
        raise SystemExit(f"asked for the {build} build, ran the {result['build']} one")
    return result


def _sweep_round(build, sweep, tmp, k):
    out = tmp / f"sweep-{build}-{k}"
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "mamr_cosim.cli", "sweep", str(sweep), "--units", "model",
                          "--workers", "2", "--out", str(out)], env=_env(build), capture_output=True,
                         text=True)
    wall = time.perf_counter() - t0
    if run.returncode not in (0, 1):
        raise SystemExit(f"the sweep failed ({build}):\n{run.stderr[-2000:]}")
    rows = list(csv.DictReader(open(out / "results.csv", newline="")))
    by_id = {r["id"]: {c: v for c, v in r.items() if c not in NOT_OUTCOMES} for r in rows}
    line = next((ln for ln in run.stdout.splitlines() + run.stderr.splitlines() if "manoeuvres/s" in ln), "")
    rate = re.search(r"([\d.]+) manoeuvres/s", line)
    return {"wall": wall, "rows": len(rows), "rate": float(rate.group(1)) if rate else len(rows) / wall,
            "outcomes": by_id}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="exp1 rounds per build (fresh process each)")
    ap.add_argument("--runs", type=int, default=3, help="exp1 runs per round and system (median)")
    ap.add_argument("--sweep-rounds", type=int, default=2, help="sweeps per build (0: no sweep)")
    ap.add_argument("--sweep", default=str(ROOT / "examples" / "robustness.toml"))
    a = ap.parse_args()
    from mamr_cosim import compiled
    from mamr_cosim.fmu.build import model_hash

    for package in (compiled.PACKAGE, f"mamr_model_{model_hash()}"):
        if not compiled.available(package=package):
            t0 = time.perf_counter()
            compiled.compile_package(package=package)
            print(f"compiled {package} in {time.perf_counter() - t0:.0f} s", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmus = _build_fmus(tmp)
        exp1 = {"python": [], "compiled": []}
        for i in range(a.rounds):
            for build in (("python", "compiled") if i % 2 == 0 else ("compiled", "python")):
                r = _exp1_round(build, fmus[build], tmp, a.runs)
                exp1[build].append(r)
                us = {k: w / r["steps"] * 1e6 for k, w in r["wall"].items()}
                print(f"round {i + 1} {build:9s}: in-process {us['inproc']:6.1f} us/step, FMUs "
                      f"{us['fmu']:6.1f} us/step (RTF {r['sim_time'] / r['wall']['fmu']:6.1f})", flush=True)
        sweeps = {"python": [], "compiled": []}
        for k in range(a.sweep_rounds):
            for build in (("python", "compiled") if k % 2 == 0 else ("compiled", "python")):
                s = _sweep_round(build, a.sweep, tmp, k)
                sweeps[build].append(s)
                print(f"sweep {k + 1} {build:9s}: {s['rows']} manoeuvres, {s['wall']:6.1f} s wall, "
                      f"{s['rate']:6.2f} manoeuvres/s on 2 workers", flush=True)
    print(f"=== medians ({a.rounds} exp1 rounds of {a.runs} runs, {a.sweep_rounds} sweeps per build)")
    med = {}
    for build, rounds in exp1.items():
        steps, sim = rounds[0]["steps"], rounds[0]["sim_time"]
        inproc = statistics.median(r["wall"]["inproc"] for r in rounds) / steps * 1e6
        fmu = statistics.median(r["wall"]["fmu"] for r in rounds) / steps * 1e6
        rate = statistics.median(s["rate"] for s in sweeps[build]) if sweeps[build] else float("nan")
        med[build] = (inproc, fmu, rate)
        print(f"{build:9s}: exp1 in-process {inproc:6.1f} us/step; FMUs {fmu:6.1f} us/step, RTF "
              f"{sim / (fmu * steps * 1e-6):6.1f}; sweep {rate:6.2f} manoeuvres/s")
    (pi, pf, pr), (ci, cf, cr) = med["python"], med["compiled"]
    print(f"compiled vs python: in-process {pi / ci:.2f} x, FMUs {pf / cf:.2f} x, sweep {cr / pr:.2f} x")
    same_exp1 = len({json.dumps(r["outcome"], sort_keys=True) for b in exp1.values() for r in b}) == 1
    all_sweeps = [s["outcomes"] for b in sweeps.values() for s in b]
    same_sweep = all(o == all_sweeps[0] for o in all_sweeps)
    print(f"same outcomes: exp1 {'yes' if same_exp1 else 'NO'}; sweep rows by id "
          f"{'yes' if same_sweep else 'NO'}")
    return 0 if same_exp1 and same_sweep else 1


if __name__ == "__main__":
    sys.exit(main())
