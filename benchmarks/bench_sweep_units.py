"""Throughput of the robustness sweep with the model units in-process, on 2 workers.

    python benchmarks/bench_sweep_units.py [--sweep examples/robustness.toml] [--params FILE.toml]

Runs ``mamr-cosim sweep SWEEP --units model --workers 2`` of the checkout it is run in (the
current folder's ``mamr_cosim`` on ``PYTHONPATH``, so ``compare_revisions.py --same-script``
can run it against an older revision) into a scratch folder and prints the manoeuvres, how
many parked, the sweep's own rate (manoeuvres per second from its summary line: the stepping,
without the cluster's start and the figures at the end) and the wall time and rate of the
whole command.  The
model build is whatever that checkout runs (compiled after ``mamr-cosim compile``).
"""

import argparse
import csv
import re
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
    # the sweep's own rate (from its first manoeuvre to its last), without the cluster's start
    # and the figures at the end, which the whole command's wall time includes
    own = re.search(r"([\d.]+) manoeuvres/s on", run.stdout + run.stderr)
    print(f"sweep {a.sweep}{' --params ' + a.params if a.params else ''}: {len(rows)} manoeuvres, "
          f"{parked} parked; sweep {float(own.group(1)) if own else float('nan'):.2f} manoeuvres/s on "
          f"2 workers; whole command {wall:.2f} s wall, {len(rows) / wall:.2f} manoeuvres/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
