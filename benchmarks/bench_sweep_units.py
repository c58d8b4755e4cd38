"""Throughput of the robustness sweep with the model units in-process, on 2 workers.

    python benchmarks/bench_sweep_units.py [--sweep examples/robustness.toml] [--params FILE.toml]

Runs ``mamr-cosim sweep SWEEP --units model --workers 2`` of the checkout it is run in (the
current folder's ``mamr_cosim`` on ``PYTHONPATH``, so ``compare_revisions.py --same-script``
can run it against an older revision) into a scratch folder and prints the manoeuvres, the
wall time of the whole command and the manoeuvres per second, and how many parked.  The
model build is whatever that checkout runs (compiled after ``mamr-cosim compile``).
"""

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default="examples/robustness.toml",
                    help="sweep file (relative to the checkout)")
    ap.add_argument("--params", default=None,
                    help="a parameter file for every manoeuvre (e.g. params/rig.toml)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "mamr_cosim.cli", "sweep", a.sweep, "--units", "model", "--workers", "2",
               "--out", str(Path(tmp) / "sweep")] + (["--params", a.params] if a.params else [])
        t0 = time.perf_counter()
        run = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if run.returncode not in (0, 1):
            raise SystemExit(f"the sweep failed:\n{run.stderr[-2000:]}")
        rows = list(csv.DictReader(open(Path(tmp) / "sweep" / "results.csv", newline="")))
    parked = sum(r.get("parked") in ("True", "true", "1") for r in rows)
    print(f"sweep {a.sweep}{' --params ' + a.params if a.params else ''}: {len(rows)} manoeuvres, "
          f"{parked} parked, {wall:.2f} s wall, {len(rows) / wall:.2f} manoeuvres/s on 2 workers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
