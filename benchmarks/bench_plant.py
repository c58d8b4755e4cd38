"""Cost of one plant substep, ideal and with each realistic effect; real-time factor of three FMUs.

    python benchmarks/bench_plant.py [--compare-with REV] [--n 20000] [--loop-rounds 5]

Prints microseconds per 1 ms substep (best of 7 calls of ``n`` substeps each, the models
timed in turn) for each friction regime, with the ideal parameters (today's defaults) and
with the effects of issue 12 (motor speed limit and force lag, brake delays, per-wheel friction, rolling
resistance), one at a time and all together as in ``params/rig.toml``.  With
``--compare-with REV`` the same cases run on the model package of git revision REV
(extracted to a temporary folder); cases whose parameters that model does not know are
shown as "-".

Then (``--loop-rounds`` > 0) the paper's first experiment at 10 ms through the FMUs, the
rounds alternating: two FMUs with the ideal plant, three FMUs (plant, MocapSensor,
controller) with a pass-through sensor, and three FMUs with ``params/rig.toml``.  Printed:
median wall time of the stepping loop, real-time factor and microseconds per communication
step, and the wall time with the FMUs' start.
"""

import argparse
import importlib
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

REGIMES = {
    "no brake": (6.0, False, False, 0.0),
    "one brake sliding": (10.0, True, False, 1.0),
    "one brake stuck (pivot)": (2.0, True, False, 0.0),
    "both brakes sliding": (0.0, True, True, 1e6),
}
EFFECTS = {
    "ideal (defaults)": {},
    "motor speed limit": {"v_noload": 1.5e9},
    "motor force lag": {"tau_motor": 0.01},
    "brake delays": {"brake_delay_on": 0.025, "brake_delay_off": 0.015},
    "per-wheel friction": {"mu_k_2": 0.63, "mu_s_2": 0.81},
    "rolling resistance": {"c_roll": 1e-9},
    "all (rig)": {"v_noload": 1.5e9, "tau_motor": 0.01, "brake_delay_on": 0.025,
                  "brake_delay_off": 0.015, "mu_k_2": 0.63, "mu_s_2": 0.81, "c_roll": 1e-9},
}
# The speed limit and rolling resistance are scaled (1.5e9 m/s, 1e-9) so that every case
# stays in its friction regime for the whole call: the code path is the realistic one, the
# motion is the ideal one.


def substep_cost(models, params, n, repeats=7):
    """Microseconds per substep, by model label and regime (None: the model lacks a parameter).

    The models are timed in turn within each repeat, so they see the same machine load.
    """
    plants = {}
    for label, model in models.items():
        try:
            plants[label] = model.Plant(model.PlantParams(**params))
        except TypeError:
            plants[label] = None
    best = {label: {r: float("inf") for r in REGIMES} for label in models}
    for name, (F, left, right, u0) in REGIMES.items():
        for _ in range(repeats):
            for label, plant in plants.items():
                if plant is None:
                    continue
                plant.reset()
                plant.u = u0
                plant.step(F, left, right, 1e-3)     # the first command (brakes take it at once)
                plant.u = u0
                t = time.perf_counter()
                plant.step(F, left, right, n * 1e-3)
                best[label][name] = min(best[label][name], (time.perf_counter() - t) / n * 1e6)
    return {label: (None if plants[label] is None else best[label]) for label in models}


def load_model_at(rev, workdir):
    """Import the model package of git revision ``rev`` under another name."""
    root = Path(__file__).resolve().parents[1]
    data = subprocess.run(["git", "-C", str(root), "archive", rev, "mamr_cosim/model"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(workdir, filter="data")
    (Path(workdir) / "mamr_cosim" / "model").rename(Path(workdir) / "model_at_rev")
    sys.path.insert(0, str(workdir))
    return importlib.import_module("model_at_rev")




def loop_cost(rounds):
    """(name, median loop wall [s], median wall with start [s], simulated time [s]) of exp1."""
    import statistics

    from mamr_cosim.fmu.build import build_all
    from mamr_cosim.params_file import load_params
    from mamr_cosim.runner import build_execution, run_parameters
    from mamr_cosim.scenarios import SCENARIOS
    from mamr_cosim.system import SystemDescription, with_sensor

    run = SCENARIOS["exp1"].runs[0]
    rig = load_params(Path(__file__).resolve().parents[1] / "params" / "rig.toml")
    with tempfile.TemporaryDirectory() as tmp:
        fmus = build_all(Path(tmp) / "fmus")
        loop = SystemDescription(plant=fmus["MamrPlant"], controller=fmus["SmcController"])

        def two():
            return loop

        def three(params):
            def make():
                plain = loop.replace(parameters={n: p for n, p in params.items() if n != "sensor"})
                return with_sensor(plain, fmus["MocapSensor"], params["sensor"])
            return make

        cases = {"2 FMUs, ideal plant": two,
                 "3 FMUs, pass-through sensor": three({"sensor": {"frame_rate": 100.0}}),
                 "3 FMUs, params/rig.toml": three(rig)}
        walls = {k: [] for k in cases}
        loops = {k: [] for k in cases}
        sim = {}
        for _ in range(rounds):
            for name, make in cases.items():
                system = make()
                t = time.perf_counter()
                result = build_execution(system).run(60.0, run_parameters(run, system),
                                                     stop_when="controller.parked")
                walls[name].append(time.perf_counter() - t)
                loops[name].append(result.wall_time)
                sim[name] = result.column("time")[-1]
    return [(name, statistics.median(loops[name]), statistics.median(walls[name]), sim[name])
            for name in cases]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare-with", metavar="REV", help="git revision to measure as well")
    parser.add_argument("--n", type=int, default=20000, help="substeps per timed call")
    parser.add_argument("--loop-rounds", type=int, default=5, help="rounds of the closed-loop runs (0: none)")
    args = parser.parse_args()
    from mamr_cosim import model

    models = {"now": model}
    with tempfile.TemporaryDirectory() as tmp:
        if args.compare_with:
            models[args.compare_with] = load_model_at(args.compare_with, tmp)
        print(f"plant substep cost [us], best of 7 x {args.n} substeps of 1 ms")
        head = "".join(f"{r[:16]:>18s}" for r in REGIMES)
        print(f"{'effect':22s}{'model':>10s}{head}")
        for effect, params in EFFECTS.items():
            costs = substep_cost(models, params, args.n)
            for label, cost in costs.items():
                cells = "".join(f"{'-':>18s}" if cost is None else f"{cost[r]:18.2f}" for r in REGIMES)
                print(f"{effect:22s}{label:>10s}{cells}")
    if args.loop_rounds > 0:
        print(f"\nexp1 at 10 ms, median of {args.loop_rounds} alternating rounds "
              "(loop: the stepping only; total: FMU start included)")
        print(f"{'':30s}{'sim [s]':>9s}{'loop [s]':>10s}{'RTF':>8s}{'us/step':>10s}{'total [s]':>11s}")
        for name, loop, wall, sim in loop_cost(args.loop_rounds):
            print(f"{name:30s}{sim:9.2f}{loop:10.3f}{sim / loop:8.1f}"
                  f"{loop / round(sim / 0.01) * 1e6:10.1f}{wall:11.3f}")


if __name__ == "__main__":
    main()
