"""Calibration wall time: one identify run, and how it grows with runs and with fitted parameters.

    python benchmarks/bench_calibrate.py [--runs 1,2,3] [--params 1,3,5] [--hil]

The logs are synthetic ``identify`` runs (the model with mu_k = 0.55, mu_s = 0.74,
I = 0.065, 1 mm and 0.3 deg of seeded pose noise, each run from another seed), so no
real-time run is needed.  Printed per case: wall time of :func:`mamr_cosim.calibration.calibrate`,
model evaluations, and the largest error of a fitted value in units of its 95 % half width.

``--hil`` also runs the Must-show of issue 13 end to end and prints its numbers: a
``mamr-cosim virtual-robot`` with those parameters and the noise, ``mamr-cosim run identify``
over its port, ``calibrate`` on the run folder, then exp1 on the same robot, replayed through
MamrPlant.fmu with the calibrated and with the default parameters (RMS position against
the measured poses), and exp1 simulated closed loop (model units) for comparison.
"""

import argparse
import json
import math
import random
import select
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mamr_cosim import calibration as C
from mamr_cosim.model import Plant, PlantParams
from mamr_cosim.model.schedule import identify_schedule

TRUTH = {"mu_k": 0.55, "mu_s": 0.74, "I": 0.065}
FIT_SETS = {1: ["mu_k"], 2: ["mu_k", "I"], 3: ["mu_k", "mu_s", "I"], 4: ["mu_k", "mu_s", "I", "m"],
            5: ["mu_k", "mu_s", "I", "m", "alpha"]}
CLI = [sys.executable, "-m", "mamr_cosim.cli"]
TOLERANT = ["--set", "plant.watchdog=1.0", "--set", "plant.link_timeout=2",
            "--set", "plant.resend_interval=0.01"]


def synthetic_run(seed, h=0.01):
    s = identify_schedule()
    p = Plant(PlantParams(**TRUTH))
    rng = random.Random(seed)
    times, cmd, poses = [], [], []
    for k in range(round(s.duration / h) + 1):
        t = k * h
        c = s.command_at(t)
        times.append(t)
        cmd.append(c)
        g = rng.gauss
        poses.append((p.x + g(0, 1e-3), p.y + g(0, 1e-3), p.theta + g(0, math.radians(0.3))))
        p.step(*c, h)
    return C.build_run(f"identify seed {seed}", "synthetic", times, cmd, poses, 0.0, {})


def case(runs, fit):
    t = time.perf_counter()
    r = C.calibrate(runs, fit)
    wall = time.perf_counter() - t
    truth = PlantParams(**TRUTH)
    worst = max(abs(p.value - getattr(truth, p.name)) / p.half_width for p in r.parameters)
    return wall, r.nfev, worst, r


def hil():
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sets = [a for k, v in TRUTH.items() for a in ("--set", f"{k}={v}")]
        noise = ["--pose-noise", "0.001", "--heading-noise", "0.3", "--seed", "3"]
        proc = subprocess.Popen([*CLI, "virtual-robot", *sets, *noise], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        try:
            select.select([proc.stdout], [], [], 30)
            port = proc.stdout.readline().strip()
            for name, extra in (("identify", []), ("exp1", ["--controller", "model"])):
                for _ in range(3):
                    r = subprocess.run([*CLI, "run", name, "--plant", port, "--out", str(tmp / name),
                                        "--json", *TOLERANT, *extra], capture_output=True, text=True)
                    if r.returncode == 0:
                        break
                summary = json.loads(r.stdout.splitlines()[-1])
                out[f"{name} link"] = {k: summary["link"][k] for k in ("jitter_p99_ms", "deadline_misses",
                                                                       "stale_samples")}
                if name == "identify":
                    t = time.perf_counter()
                    r = subprocess.run([*CLI, "calibrate", str(tmp / name / name), "--fit", "mu_k,mu_s,I",
                                        "--json", "--out", str(tmp / "robot.toml")],
                                       capture_output=True, text=True)
                    out["calibrate wall [s]"] = round(time.perf_counter() - t, 1)
                    report = json.loads(r.stdout)
                    out["fitted"] = {p["name"]: (p["value"], p["half_width_95"])
                                     for p in report["parameters"]}
                    out["identify runs"] = report["runs"]
                    grid = C.calibrate([C.load_run(tmp / name / name, timing="grid")],
                                       ["mu_k", "mu_s", "I"])
                    out["fitted on the master's grid"] = {p.name: (p.value, p.half_width)
                                                          for p in grid.parameters}
        finally:
            proc.terminate()
            proc.communicate(timeout=10)
        from mamr_cosim.cosim.fmi import FmuUnit
        from mamr_cosim.fmu.build import ensure_fmus
        from mamr_cosim.params_file import load_params
        from mamr_cosim.plots import read_trajectory

        fitted = load_params(tmp / "robot.toml")["plant"]
        exp1 = C.load_run(tmp / "exp1" / "exp1")
        fmu = ensure_fmus()["MamrPlant"]
        for label, params in (("calibrated", fitted), ("defaults", {}), ("truth", TRUTH)):
            out[f"exp1 replay RMS, {label} [mm]"] = round(
                1e3 * C.pose_rms(exp1, C.replay(exp1, FmuUnit(fmu, "plant"), params))[0], 2)
        measured = read_trajectory(tmp / "exp1" / "exp1" / "trajectory.csv")
        for label, params in (("calibrated", fitted), ("defaults", {}), ("truth", TRUTH)):
            sets = [a for k, v in params.items() for a in ("--set", f"plant.{k}={v}")]
            subprocess.run([*CLI, "run", "exp1", "--plant", "model", "--controller", "model", "--out",
                            str(tmp / label), *sets], capture_output=True, check=True)
            sim = read_trajectory(tmp / label / "exp1" / "trajectory.csv")
            n = max(len(sim["time"]), len(measured["time"]))
            e = 0.0
            for k in range(n):
                i, j = min(k, len(sim["time"]) - 1), min(k, len(measured["time"]) - 1)
                e += ((sim["plant.x"][i] - measured["plant.x"][j]) ** 2
                      + (sim["plant.y"][i] - measured["plant.y"][j]) ** 2)
            out[f"exp1 closed loop RMS, {label} [mm]"] = round(1e3 * math.sqrt(e / n), 1)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="1,2,3", help="numbers of runs to fit together (3 parameters)")
    ap.add_argument("--params", default="1,3,5", help="numbers of fitted parameters (one run)")
    ap.add_argument("--hil", action="store_true",
                    help="also the virtual-robot end to end (real time, ~2 min)")
    args = ap.parse_args()
    pool = {}
    print("runs  params  wall [s]  evaluations  worst |error| / half width")
    for n in [int(v) for v in args.runs.split(",") if v]:
        runs = [pool.setdefault(s, synthetic_run(s)) for s in range(1, n + 1)]
        wall, nfev, worst, _ = case(runs, FIT_SETS[3])
        print(f"{n:4d}  {3:6d}  {wall:8.1f}  {nfev:11d}  {worst:.2f}", flush=True)
    for m in [int(v) for v in args.params.split(",") if v]:
        wall, nfev, worst, r = case([pool.setdefault(1, synthetic_run(1))], FIT_SETS[m])
        print(f"{1:4d}  {m:6d}  {wall:8.1f}  {nfev:11d}  {worst:.2f}  ({', '.join(FIT_SETS[m])})", flush=True)
    if args.hil:
        for k, v in hil().items():
            print(f"{k}: {v}")


if __name__ == "__main__":
    main()
