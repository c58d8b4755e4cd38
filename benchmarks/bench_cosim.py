"""Cost of the first experiment through the FMUs against the same run in-process.

    python benchmarks/bench_cosim.py [--rounds 7]

Prints, for the paper's first experiment at 10 ms communication and 1 ms substep:
wall time and real-time factor through the two FMUs; the same run through the
same master on the model code without FMI; the FMI overhead as a ratio; and the
cost of one plant substep in microseconds (per friction regime).  Both sides run the
model build that is there: compiled after ``mamr-cosim compile`` (the line "model build"
says which), else the Python sources.  FMU and
in-process runs alternate round by round and the medians are reported, so both
sides see the same machine load.
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from mamr_cosim.fmu.build import build_all
from mamr_cosim.model import Plant, PlantParams
from mamr_cosim.runner import run_scenario
from mamr_cosim.scenarios import SCENARIOS
from mamr_cosim.system import SystemDescription


def _build():
    """``compiled`` or ``python``: which build of the model ran (a revision before the compiled
    build existed ran Python)."""
    try:
        from mamr_cosim.compiled import active
    except ImportError:
        return "python"
    return active()


def substep_cost(n=20000):
    """Microseconds per plant substep in each friction regime (1 ms substeps)."""
    out = {}
    cases = {
        "no brake": (6.0, False, False, 0.0),
        "one brake sliding": (10.0, True, False, 1.0),
        "one brake stuck (pivot)": (2.0, True, False, 0.0),
        "both brakes sliding": (0.0, True, True, 1e6),
    }
    for name, (F, left, right, u0) in cases.items():
        plant = Plant(PlantParams())
        best = float("inf")
        for _ in range(5):
            plant.reset()
            plant.u = u0
            t = time.perf_counter()
            plant.step(F, left, right, n * 1e-3)        # n substeps of 1 ms in one call
            best = min(best, (time.perf_counter() - t) / n * 1e6)
        out[name] = best
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    run = SCENARIOS["exp1"].runs[0]
    with tempfile.TemporaryDirectory() as tmp:
        fmus = build_all(Path(tmp) / "fmus")
        systems = {
            "FMUs (fmpy + pythonfmu)": SystemDescription(plant=fmus["MamrPlant"],
                                                         controller=fmus["SmcController"]),
            "in-process model": SystemDescription(plant="model", controller="model"),
        }
        loop = {k: [] for k in systems}
        total = {k: [] for k in systems}
        sim_time = None
        for _ in range(args.rounds):
            for name, system in systems.items():
                t = time.perf_counter()
                summary, result = run_scenario(run, system, Path(tmp) / "run")
                total[name].append(time.perf_counter() - t)
                loop[name].append(result.wall_time)
                sim_time = summary["sim_time"]
    fmu, ref = "FMUs (fmpy + pythonfmu)", "in-process model"
    steps = round(sim_time / 0.01)
    print(f"exp1: {sim_time:.2f} s simulated, {steps} communication steps of 10 ms, 1 ms substep, "
          f"median of {args.rounds} alternating rounds")
    print(f"model build: {_build()} (mamr-cosim compile; MAMR_COSIM_COMPILED=0 for the Python sources)")
    print(f"{'':28s}{'loop wall [s]':>14s}{'RTF':>10s}{'us/step':>10s}{'incl. setup [s]':>17s}")
    for name in systems:
        w = statistics.median(loop[name])
        print(f"{name:28s}{w:14.4f}{sim_time / w:10.1f}{w / steps * 1e6:10.1f}"
              f"{statistics.median(total[name]):17.4f}")
    w_fmu, w_ref = statistics.median(loop[fmu]), statistics.median(loop[ref])
    print(f"FMI overhead: {(w_fmu - w_ref) / w_ref * 100:.1f} % of the in-process run "
          f"(FMU/in-process = {w_fmu / w_ref:.2f})")
    print("plant substep cost [us]:")
    for name, us in substep_cost().items():
        print(f"  {name:26s}{us:6.2f}")


if __name__ == "__main__":
    main()
