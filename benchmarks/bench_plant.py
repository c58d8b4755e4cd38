"""Cost of one plant substep, ideal and with each realistic effect, now and at another revision.

    python benchmarks/bench_plant.py [--compare-with REV] [--n 20000]

Prints microseconds per 1 ms substep (best of 5 calls of ``n`` substeps each) for each
friction regime, with the ideal parameters (today's defaults) and with the effects of
issue 12 (motor speed limit and force lag, brake delays, per-wheel friction, rolling
resistance), one at a time and all together as in ``params/rig.toml``.  With
``--compare-with REV`` the same cases run on the model package of git revision REV
(extracted to a temporary folder); cases whose parameters that model does not know are
shown as "-".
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


def substep_cost(model, params, n):
    """Microseconds per substep for each regime, or None when ``model`` lacks a parameter."""
    try:
        p = model.PlantParams(**params)
    except TypeError:
        return None
    out = {}
    for name, (F, left, right, u0) in REGIMES.items():
        plant = model.Plant(p)
        best = float("inf")
        for _ in range(5):
            plant.reset()
            plant.u = u0
            plant.step(F, left, right, 1e-3)     # the first command (brakes take it at once)
            plant.u = u0
            t = time.perf_counter()
            plant.step(F, left, right, n * 1e-3)
            best = min(best, (time.perf_counter() - t) / n * 1e6)
        out[name] = best
    return out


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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare-with", metavar="REV", help="git revision to measure as well")
    parser.add_argument("--n", type=int, default=20000, help="substeps per timed call")
    args = parser.parse_args()
    from mamr_cosim import model

    models = {"now": model}
    with tempfile.TemporaryDirectory() as tmp:
        if args.compare_with:
            models[args.compare_with] = load_model_at(args.compare_with, tmp)
        print(f"plant substep cost [us], best of 5 x {args.n} substeps of 1 ms")
        head = "".join(f"{r[:16]:>18s}" for r in REGIMES)
        print(f"{'effect':22s}{'model':>10s}{head}")
        for effect, params in EFFECTS.items():
            for label, m in models.items():
                cost = substep_cost(m, params, args.n)
                cells = "".join(f"{'-':>18s}" if cost is None else f"{cost[r]:18.2f}" for r in REGIMES)
                print(f"{effect:22s}{label:>10s}{cells}")


if __name__ == "__main__":
    main()
